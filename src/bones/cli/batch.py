"""``bones batch JOB INPUTS... -o DIR``: one job over many files on a Dask cluster."""

from __future__ import annotations

import argparse
import sys
from typing import Any

from bones.retarget.profile import ROOT_MODES

#: Each job's own options: (flag, the job's field, argparse keywords).
JOB_OPTIONS: dict[str, list[tuple[str, str, dict[str, Any]]]] = {
    "convert": [("--to", "to", {"required": True, "metavar": "FORMAT",
                                "help": "the output format: native, bvh, gltf, tutorial, or a "
                                "suffix (json, glb, gltf, bvh, txt)"})],
    "features": [
        ("--format", "format", {"choices": ("parquet", "npz"), "default": "parquet",
                                "help": "one Parquet dataset OUT/features/ (default) or an "
                                "OUT/REL.features.npz per file"}),
        ("--fps", "fps", {"type": float, "default": 30.0,
                          "help": "sampling rate for files without a frame time of their own "
                          "(BVH files keep theirs; default 30)"}),
        ("--height-tol", "height_tol", {"type": float, "default": 0.05,
                                        "help": "contact: a foot within this fraction of the "
                                        "rest height of the clip's ground (default 0.05)"}),
        ("--speed-tol", "speed_tol", {"type": float, "default": 0.5,
                                      "help": "contact: and slower than this many rest heights "
                                      "per second (default 0.5)"}),
    ],
    "render": [
        ("--thumbnail", "thumbnail", {"choices": ("gif", "png"), "default": "gif",
                                      "help": "a GIF of the clip's start (default) or a PNG "
                                      "strip of poses spread over the clip"}),
        ("--size", "size", {"default": "160x160", "help": "WIDTHxHEIGHT of one frame"}),
        ("--fps", "fps", {"type": float, "default": 10.0, "help": "GIF frame rate (default 10)"}),
        ("--seconds", "seconds", {"type": float, "default": 10.0,
                                  "help": "GIF: at most this much of the clip (default 10)"}),
        ("--frames", "frames", {"type": int, "default": 8,
                                "help": "PNG strip: poses side by side (default 8)"}),
    ],
    "retarget": [
        ("--target", "target", {"required": True, "metavar": "FILE",
                                "help": "the file with the skeleton (and meshes) to move "
                                "every clip onto"}),
        ("--to", "to", {"default": "", "metavar": "FORMAT",
                        "help": "the output format (default: the target file's)"}),
        ("--reference", "reference", {"default": "tpose",
                                      "help": "tpose (default), rest or a frame number: the "
                                      "poses matched between the skeletons"}),
        ("--root", "root", {"choices": ROOT_MODES, "default": "scale",
                            "help": "hips motion: scaled by the leg lengths (default), kept "
                            "or in place"}),
        ("--plant-feet", "plant_feet", {"action": "store_true",
                                        "help": "hold the feet still where they rest on the "
                                        "ground"}),
    ],
    "validate": [],
    "info": [],
}

SUMMARIES = {
    "convert": "every file in another format",
    "features": "world joint positions, velocities, foot contacts, clip statistics",
    "render": "a thumbnail of every file (GIF or PNG strip)",
    "retarget": "every clip moved onto one target skeleton (bones.retarget)",
    "validate": "load every file with all checks; report errors and warnings",
    "info": "a table of every file: joints, frames, duration, fps, warnings",
}


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "batch", description="Run one job over many files at once on Dask: a local cluster "
        "of one process per core by default, or an existing cluster (--scheduler). A bad "
        "file is a row of the report (OUT/report.csv, OUT/report.json), never a stopped "
        "batch; a re-run on the same OUT skips the files already done (OUT/manifest.jsonl).")
    jobs = p.add_subparsers(dest="job", metavar="JOB", required=True)
    for name, options in JOB_OPTIONS.items():
        j = jobs.add_parser(name, help=SUMMARIES[name], description=SUMMARIES[name] + ".")
        j.add_argument("inputs", nargs="+", metavar="INPUT",
                       help="files, folders (searched recursively by suffix), glob patterns "
                       "or @LIST (a text file naming one input per line)")
        for flag, dest, kwargs in options:
            j.add_argument(flag, dest=dest, **kwargs)
        _add_common(j)
        j.set_defaults(run=run, job_fields=[dest for _, dest, _ in options])


def _add_common(p: argparse.ArgumentParser) -> None:
    p.add_argument("-o", "--output", metavar="DIR",
                   help="the output folder: outputs, report and resume manifest (needed by "
                   "convert, features and render)")
    p.add_argument("--strict", action="store_true", help="treat the readers' warnings as "
                   "errors")
    p.add_argument("--suffix", action="append", metavar="SUFFIX",
                   help="in folders, take files with this suffix (repeatable; default: every "
                   "format bones reads)")
    p.add_argument("--workers", type=int, metavar="N",
                   help="local worker processes (default: one per core)")
    p.add_argument("--scheduler", metavar="tcp://HOST:PORT",
                   help="run on this existing Dask cluster instead of a local one")
    p.add_argument("--connect-timeout", type=float, default=10.0, metavar="S",
                   help="seconds to wait for --scheduler (default 10)")
    p.add_argument("--memory-limit", metavar="BYTES",
                   help="per local worker, e.g. 2GiB: a worker past it restarts and its task "
                   "runs once more elsewhere")
    p.add_argument("--time-limit", type=float, metavar="S",
                   help="seconds per file; a file past it is an error row")
    p.add_argument("--group", type=int, default=16, metavar="N",
                   help="at most N small files per task (default 16)")
    p.add_argument("--fresh", action="store_true",
                   help="redo every file, even those an earlier run finished (no hashing; "
                   "the manifest is neither read nor written)")
    p.add_argument("--dashboard", action="store_true",
                   help="serve Dask's dashboard and print its link")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")


def run(args: argparse.Namespace) -> int:
    from bones.batch.runner import run as run_batch

    if args.group < 1:
        raise ValueError(f"--group must be at least 1, got {args.group}")
    options = {name: getattr(args, name) for name in args.job_fields}
    try:
        report = run_batch(args.job, args.inputs, args.output, scheduler=args.scheduler,
                           workers=args.workers, memory_limit=args.memory_limit,
                           time_limit=args.time_limit, resume=not args.fresh,
                           suffixes=args.suffix, group_files=args.group,
                           progress=not args.no_progress, dashboard=args.dashboard,
                           connect_timeout=args.connect_timeout, strict=args.strict,
                           **options)
    except KeyboardInterrupt:
        print("bones batch: interrupted; run the same command again to resume",
              file=sys.stderr)
        return 130
    print(report.line())
    for row in report.errors[:20]:
        print(f"  {row['error']}: {row['message']}")
    if len(report.errors) > 20:
        print(f"  ... {len(report.errors) - 20} more in the report")
    if args.output:
        print(f"report: {args.output}/report.csv, {args.output}/report.json")
    return 1 if report.errors else 0
