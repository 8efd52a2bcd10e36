"""``bones.batch.run``: one job over many files, on a Dask cluster, with a report."""

from __future__ import annotations

import os
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from bones.batch import engine
from bones.batch.inputs import Input, discover
from bones.batch.jobs import Job, make_job
from bones.batch.manifest import Manifest, file_hashes, task_key
from bones.batch.report import Report

if TYPE_CHECKING:
    from distributed import Client


def run(job: str | Job, inputs: Sequence[str | os.PathLike] | str | os.PathLike,
        out_dir: str | os.PathLike | None = None, *, client: Client | None = None,
        scheduler: str | None = None, workers: int | None = None,
        memory_limit: str | int | None = None, time_limit: float | None = None,
        resume: bool = True, suffixes: Sequence[str] | None = None,
        group_files: int = engine.GROUP_FILES, group_bytes: int = engine.GROUP_BYTES,
        progress: bool = False, dashboard: bool = False,
        connect_timeout: float = engine.CONNECT_TIMEOUT,
        on_row: Callable[[dict[str, Any]], None] | None = None, **options: Any) -> Report:
    """Run `job` on every file `inputs` name (see :func:`bones.batch.inputs.discover`) and
    return the :class:`Report` (also written to OUT_DIR/report.csv and report.json).

    job: a name (convert, features, render, validate, info) with its `options` (convert:
    ``to="json"``), or a :class:`bones.batch.jobs.Job`. out_dir: where outputs, the report
    and the resume manifest go (needed by jobs that write files). client: run on this Dask
    client; else on the cluster at `scheduler`, else on a fresh LocalCluster of `workers`
    processes (one thread each, `memory_limit` each). time_limit: seconds per file.
    resume: skip inputs that an earlier run on OUT_DIR finished (same bytes, job and
    options, outputs still there). progress: a tqdm bar on stderr (files/s, ETA).
    on_row: called with each file's row as it arrives. For the features job,
    ``report.features()`` reads the Parquet dataset back as a DataFrame.
    """
    started = time.perf_counter()
    if isinstance(job, str):
        job = make_job(job, **options)
    elif options:
        raise ValueError(f"options {sorted(options)} go with a job given by name")
    if time_limit is not None and not time_limit > 0:
        raise ValueError(f"the time limit must be a positive number of seconds, got {time_limit}")
    given = [inputs] if isinstance(inputs, (str, os.PathLike)) else list(inputs)
    out = _output_folder(out_dir, job)
    items = discover(given, suffixes=suffixes, exclude=out)
    if not items:
        raise FileNotFoundError(2, "no input files found", " ".join(map(str, given)))
    _check_outputs(job, items, out)
    if out is not None:
        out.mkdir(parents=True, exist_ok=True)
    report = Report(job.name, job.options(), None if out is None else str(out))
    manifest = Manifest(out) if out is not None and resume else None
    keys, todo = _skip_finished(job, items, out, manifest, report)
    if todo:
        with engine.open_client(client, scheduler=scheduler, workers=workers,
                                memory_limit=memory_limit, dashboard=dashboard,
                                timeout=connect_timeout) as c:
            report.startup_seconds = time.perf_counter() - started
            report.workers = len(c.scheduler_info(n_workers=-1).get("workers", {}))
            if dashboard and c.dashboard_link:
                print(f"bones batch: Dask dashboard at {c.dashboard_link}", file=sys.stderr)
            tasks = engine.Tasks(c, job, engine.group_inputs(todo, group_files, group_bytes),
                                 out, time_limit)
            try:
                _collect(tasks, report, keys, manifest, progress, on_row, len(items))
            finally:
                tasks.cancel()
                report.tasks = tasks.submitted
                if manifest is not None:
                    manifest.close()
    report.rows.sort(key=lambda r: (r["rel"], r["file"]))
    report.wall_seconds = time.perf_counter() - started
    if out is not None:
        _write_results(report, out)
    return report


def _output_folder(out_dir: str | os.PathLike | None, job: Job) -> Path | None:
    if out_dir is None:
        if job.writes:
            raise ValueError(f"the {job.name} job writes files: give an output folder (-o DIR)")
        return None
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise ValueError(f"{out} is a file; the output (-o) must be a folder")
    return out


def _check_outputs(job: Job, items: list[Input], out: Path | None) -> None:
    """ValueError where two inputs would write one output file."""
    seen: dict[Path, Path] = {}
    for item in items:
        for path in job.outputs(item, out):
            other = seen.setdefault(path, item.path)
            if other != item.path:
                raise ValueError(f"{other} and {item.path} would both write {path}; give "
                                 "their folders instead, or rename one")


def _skip_finished(job: Job, items: list[Input], out: Path | None,
                   manifest: Manifest | None, report: Report
                   ) -> tuple[dict[str, str], list[Input]]:
    """(manifest key by input path, the inputs still to do); the finished ones go into the
    report as skipped rows."""
    if manifest is None:
        return {}, items
    fingerprint = job.fingerprint()
    hashes = file_hashes([i.path for i in items])
    keys = {str(i.path): task_key(h, fingerprint)
            for i, h in zip(items, hashes, strict=True) if h is not None}
    finished = manifest.finished()
    todo = []
    for item in items:
        row = finished.get(keys.get(str(item.path), ""))
        if row is not None and all(p.exists() for p in job.outputs(item, out)):
            report.rows.append({**row, "file": str(item.path), "rel": str(item.rel),
                                "status": "skipped"})
            report.stats.extend(row.get("stats", []))
        else:
            todo.append(item)
    return keys, todo


def _collect(tasks: engine.Tasks, report: Report, keys: dict[str, str],
             manifest: Manifest | None, progress: bool,
             on_row: Callable[[dict[str, Any]], None] | None, total: int) -> None:
    """Take each row as it arrives: into the report, the manifest (when done) and the
    progress bar."""
    from tqdm import tqdm

    skipped = len(report.rows)
    with tqdm(total=total, initial=skipped, unit="file", desc=f"bones batch {tasks.job.name}",
              disable=not progress, file=sys.stderr, smoothing=0.1) as bar:
        for row in tasks.rows():
            report.rows.append(row)
            report.stats.extend(row.get("stats", []))
            if manifest is not None and row["status"] == "ok" and row["file"] in keys:
                manifest.record(keys[row["file"]], row)
            bar.update()
            if on_row is not None:
                on_row(row)


def _write_results(report: Report, out: Path) -> None:
    """report.csv / report.json, and clip_stats.parquet for a features job."""
    for row in report.rows:
        row.pop("stats", None)
    if report.stats and report.options.get("format") == "parquet":
        import pyarrow as pa

        from bones.batch.features import parquet_bytes
        from bones.io.files import write_bytes_atomic

        write_bytes_atomic(out / "clip_stats.parquet",
                           parquet_bytes(pa.Table.from_pylist(report.stats)))
    report.write(out)
