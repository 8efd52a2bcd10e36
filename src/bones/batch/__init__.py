"""Many files at once: one job (convert, features, render, validate, info) over a motion
library on a Dask cluster, a LocalCluster by default, with a report and resumable runs.

::

    from bones import batch
    report = batch.run("convert", ["mocap/"], "out/", to="json")
    report.counts            # {'files': 2548, 'ok': 2545, 'error': 3, 'skipped': 0}
    report = batch.run("features", ["mocap/"], "feat/")
    frame = report.features()  # pandas DataFrame: one row per (clip, frame, joint)

``import bones.batch`` is light: Dask, pandas and pyarrow load when a batch runs.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from bones import _lazy_exports

#: Public name -> the module that defines it.
_EXPORTS: dict[str, str] = {
    "Input": "bones.batch.inputs",
    "discover": "bones.batch.inputs",
    "JOBS": "bones.batch.jobs",
    "Job": "bones.batch.jobs",
    "make_job": "bones.batch.jobs",
    "local_cluster": "bones.batch.engine",
    "Report": "bones.batch.report",
    "run": "bones.batch.runner",
}

__all__ = ["JOBS", "Input", "Job", "Report", "discover", "local_cluster", "make_job", "run"]

__getattr__, __dir__ = _lazy_exports("bones.batch", _EXPORTS, globals())

if TYPE_CHECKING:
    from bones.batch.engine import local_cluster
    from bones.batch.inputs import Input, discover
    from bones.batch.jobs import JOBS, Job, make_job
    from bones.batch.report import Report
    from bones.batch.runner import run
