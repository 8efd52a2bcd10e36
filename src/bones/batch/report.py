"""The report of a batch: one row per input file, counts and timings; written as CSV (the
rows) and JSON (the summary and the rows)."""

from __future__ import annotations

import csv
import io
import json
import math
import os
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    import pandas as pd

#: The columns every row has, first in the CSV; a job's own fields follow.
COLUMNS = ("file", "rel", "status", "error", "message", "seconds", "worker", "output")
#: Row statuses: done now, failed (the row says why), done by an earlier run.
STATUSES = ("ok", "error", "skipped")


@dataclass
class Report:
    """What a batch did.

    rows: one dict per input (see :data:`COLUMNS`; ``seconds`` is the time the worker spent
    on the file); stats: the features job's clip statistics, one dict per clip; wall_seconds:
    the whole run; startup_seconds: of it, the time before the first task went out (finding
    and hashing the inputs, starting or reaching the cluster); workers: how many ran it (0
    where every file was done before: no cluster is needed then); tasks: the tasks
    submitted (groups of small files, and singles split off groups whose worker died).
    """

    job: str
    options: dict[str, Any]
    out_dir: str | None
    rows: list[dict[str, Any]] = field(default_factory=list)
    stats: list[dict[str, Any]] = field(default_factory=list)
    wall_seconds: float = 0.0
    startup_seconds: float = 0.0
    workers: int = 0
    tasks: int = 0

    @property
    def counts(self) -> dict[str, int]:
        """files, ok, error and skipped."""
        c = Counter(r["status"] for r in self.rows)
        return {"files": len(self.rows), **{s: c.get(s, 0) for s in STATUSES}}

    @property
    def errors(self) -> list[dict[str, Any]]:
        return [r for r in self.rows if r["status"] == "error"]

    def timings(self) -> dict[str, float]:
        """wall_seconds, startup_seconds, work_seconds (the workers' time on files done
        now), files_per_second (files done now over the wall time after start-up)."""
        done = [r for r in self.rows if r["status"] != "skipped"]
        busy = self.wall_seconds - self.startup_seconds
        return {"wall_seconds": self.wall_seconds, "startup_seconds": self.startup_seconds,
                "work_seconds": float(sum(r.get("seconds", 0.0) for r in done)),
                "files_per_second": len(done) / busy if busy > 0 else math.nan}

    def summary(self) -> dict[str, Any]:
        return {"job": self.job, "options": self.options, "out_dir": self.out_dir,
                "counts": self.counts, "timings": self.timings(), "workers": self.workers,
                "tasks": self.tasks}

    def line(self) -> str:
        """One line for a terminal: counts and speed."""
        c, t = self.counts, self.timings()
        return (f"{self.job}: {c['files']} files: {c['ok']} done, {c['error']} failed, "
                f"{c['skipped']} skipped (done before) in {t['wall_seconds']:.1f} s on "
                f"{self.workers} worker(s), {t['files_per_second']:.1f} files/s")

    def columns(self) -> list[str]:
        extra = sorted({k for r in self.rows for k in r} - set(COLUMNS))
        return [*COLUMNS, *extra]

    def csv_text(self) -> str:
        buf = io.StringIO()
        writer = csv.DictWriter(buf, self.columns(), restval="", lineterminator="\n")
        writer.writeheader()
        writer.writerows(self.rows)
        return buf.getvalue()

    def json_text(self) -> str:
        return json.dumps({**self.summary(), "rows": self.rows}, indent=1, default=str)

    def write(self, folder: str | os.PathLike) -> list[Path]:
        """report.csv and report.json in `folder` (atomically); the paths written."""
        from bones.io.files import write_text_atomic

        paths = [Path(folder, "report.csv"), Path(folder, "report.json")]
        write_text_atomic(paths[0], self.csv_text())
        write_text_atomic(paths[1], self.json_text())
        return paths

    def to_frame(self) -> pd.DataFrame:
        """The rows as a pandas DataFrame."""
        import pandas as pd

        return pd.DataFrame(self.rows, columns=self.columns())

    def features(self, *, lazy: bool = False) -> Any:
        """The features job's Parquet dataset (OUT/features) as a pandas DataFrame, or with
        lazy=True a Dask DataFrame that reads it part by part."""
        if self.job != "features" or self.options.get("format") != "parquet":
            raise ValueError("only a features job with format parquet has a dataset")
        path = Path(self.out_dir or ".", "features")
        if lazy:
            import dask.dataframe as dd

            return dd.read_parquet(str(path))
        import pandas as pd

        return pd.read_parquet(path)

    def stats_frame(self) -> pd.DataFrame:
        """The features job's clip statistics as a pandas DataFrame, one row per clip."""
        import pandas as pd

        return pd.DataFrame(self.stats)
