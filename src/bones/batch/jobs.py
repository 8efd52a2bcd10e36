"""The jobs a batch runs on each file: what they read, what they write and the fields they
add to the report. A job is a frozen dataclass of its options (so it pickles to the workers
and its options key the resume manifest); ``run_file`` is a pure function of the input that
writes its outputs atomically and returns the report row's fields."""

from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, ClassVar

from bones.retarget.profile import ROOT_MODES

if TYPE_CHECKING:
    from bones.batch.inputs import Input
    from bones.io.asset import Asset

@dataclass(frozen=True)
class Job:
    """A batch job: its options are its fields. Subclasses set `name`, whether they write
    files (`writes`), and implement :meth:`run_file` (and :meth:`outputs` where they write)."""

    name: ClassVar[str] = ""
    writes: ClassVar[bool] = False
    #: Treat the readers' warnings as errors.
    strict: bool = False

    def options(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    def fingerprint(self) -> str:
        """The job and its options as one string: with the input's hash it keys the resume
        manifest (same bones version, job and options: the same output)."""
        from bones import __version__

        return json.dumps({"job": self.name, "bones": __version__, **self.options()},
                          sort_keys=True)

    def outputs(self, item: Input, out_dir: Path | None) -> list[Path]:
        """The files :meth:`run_file` writes for `item` under `out_dir`."""
        return []

    def run_file(self, item: Input, out_dir: Path | None) -> dict[str, Any]:
        """Do the job on one file; the fields it adds to the file's report row."""
        raise NotImplementedError

    def load(self, item: Input) -> Asset:
        from bones.io.registry import load

        return load(item.path, strict=self.strict)


def _check_number(job: Job, option: str, *, zero_ok: bool = False) -> None:
    """ValueError unless the job's `option` is a finite number above 0 (or at least 0)."""
    value = getattr(job, option)
    if not (math.isfinite(value) and (value >= 0 if zero_ok else value > 0)):
        kind = "a number of at least 0" if zero_ok else "a positive number"
        raise ValueError(f"{job.name} --{option.replace('_', '-')} must be {kind}, got {value}")


def _write_place(path: Path) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    return path


def _one_line(items: list[str]) -> str:
    return " | ".join(" ".join(str(i).splitlines()) for i in items)


@dataclass(frozen=True)
class ConvertJob(Job):
    """Read each file and write it in another format (``bones convert`` on every file):
    OUT/REL with the format's suffix. `to`: a format name (native, bvh, gltf, tutorial) or a
    suffix (json, glb, gltf, bvh, txt)."""

    name: ClassVar[str] = "convert"
    writes: ClassVar[bool] = True
    to: str = ""

    def __post_init__(self) -> None:
        self.target()

    def target(self) -> tuple[str, str]:
        """(format name, output suffix) that `to` names; ValueError for anything else."""
        from bones.io.registry import FORMATS

        wanted = self.to.lower().lstrip(".")
        for f in FORMATS:
            if f.write is None:
                continue
            if wanted == f.name:
                return f.name, f.suffixes[0]
            if "." + wanted in f.suffixes:
                return f.name, "." + wanted
        known = ", ".join(f"{f.name} ({' '.join(f.suffixes)})" for f in FORMATS if f.write)
        raise ValueError(f"convert needs --to FORMAT, one of {known}; got {self.to!r}"
                         if self.to else f"convert needs --to FORMAT, one of {known}")

    def outputs(self, item: Input, out_dir: Path | None) -> list[Path]:
        return [Path(out_dir, item.rel.with_suffix(self.target()[1]))]

    def run_file(self, item: Input, out_dir: Path | None) -> dict[str, Any]:
        from bones.io.registry import save

        asset = self.load(item)
        (out,) = self.outputs(item, out_dir)
        notes = save(asset, _write_place(out), format=self.target()[0])
        return {"output": str(out), "warnings": len(asset.warnings),
                "notes": _one_line(notes)}


@dataclass(frozen=True)
class ValidateJob(Job):
    """Read each file with every load check and report its warnings (errors with strict)."""

    name: ClassVar[str] = "validate"

    def run_file(self, item: Input, out_dir: Path | None) -> dict[str, Any]:
        asset = self.load(item)
        return {"format": asset.format, "warnings": len(asset.warnings),
                "warning_text": _one_line(asset.warnings)}


@dataclass(frozen=True)
class InfoJob(Job):
    """A table of every file: format, dimension, joints, clips, frames and duration of the
    longest clip, fps (from the file's frame time; NaN for keyframe formats), skins,
    warnings."""

    name: ClassVar[str] = "info"

    def run_file(self, item: Input, out_dir: Path | None) -> dict[str, Any]:
        asset = self.load(item)
        frame_time = asset.extras.get("bvh", {}).get("frame_time")
        longest = max(asset.clips.values(), key=lambda c: c.duration, default=None)
        duration = float(longest.duration) if longest is not None else 0.0
        frames = (math.floor(duration / frame_time + 1e-6) + 1
                  if frame_time and longest is not None
                  else (longest.key_count if longest is not None else 0))
        return {"format": asset.format, "dim": asset.skeleton.dim,
                "joints": asset.skeleton.n_bones, "clips": len(asset.clips),
                "frames": frames, "duration": duration,
                "fps": 1.0 / frame_time if frame_time else float("nan"),
                "skins": len(asset.skins), "warnings": len(asset.warnings)}


@dataclass(frozen=True)
class FeaturesJob(Job):
    """Per clip: world joint positions, velocities, foot contacts and clip statistics (see
    :mod:`bones.batch.features`). format parquet: one Parquet dataset, OUT/features/REL.parquet
    per file (and OUT/clip_stats.parquet for the whole batch); npz: OUT/REL.features.npz.
    fps: the sampling rate for files without a frame time of their own (BVH has one)."""

    name: ClassVar[str] = "features"
    writes: ClassVar[bool] = True
    format: str = "parquet"
    fps: float = 30.0
    height_tol: float = 0.05
    speed_tol: float = 0.5

    def __post_init__(self) -> None:
        if self.format not in ("parquet", "npz"):
            raise ValueError(f"features --format must be parquet or npz, got {self.format!r}")
        _check_number(self, "fps")
        _check_number(self, "height_tol", zero_ok=True)
        _check_number(self, "speed_tol", zero_ok=True)

    def outputs(self, item: Input, out_dir: Path | None) -> list[Path]:
        if self.format == "npz":
            return [Path(out_dir, item.rel.with_suffix(".features.npz"))]
        return [Path(out_dir, "features", item.rel.with_suffix(".parquet"))]

    def run_file(self, item: Input, out_dir: Path | None) -> dict[str, Any]:
        from bones.batch import features
        from bones.io.files import write_bytes_atomic

        asset = self.load(item)
        if not asset.clips:
            raise ValueError(f"{item.path}: the file has no clips to take features from")
        clips = [features.clip_features(asset, name, fps=self.fps, height_tol=self.height_tol,
                                        speed_tol=self.speed_tol) for name in asset.clips]
        (out,) = self.outputs(item, out_dir)
        data = (features.npz_bytes(clips) if self.format == "npz"
                else features.parquet_bytes(features.arrow_table(str(item.rel), clips)))
        write_bytes_atomic(_write_place(out), data)
        return {"output": str(out), "clips": len(clips),
                "frames": sum(len(c.times) for c in clips),
                "stats": [{"file": str(item.rel), **c.stats} for c in clips]}


@dataclass(frozen=True)
class RenderJob(Job):
    """A thumbnail of each file's first clip (or its setup pose), rendered headless through
    EGL: thumbnail gif (OUT/REL.gif, the first `seconds` at `fps`) or png (OUT/REL.png, a
    strip of `frames` poses spread over the clip, side by side). size: WIDTHxHEIGHT of one
    frame."""

    name: ClassVar[str] = "render"
    writes: ClassVar[bool] = True
    thumbnail: str = "gif"
    size: str = "160x160"
    fps: float = 10.0
    seconds: float = 10.0
    frames: int = 8

    def __post_init__(self) -> None:
        if self.thumbnail not in ("gif", "png"):
            raise ValueError(f"render --thumbnail must be gif or png, got {self.thumbnail!r}")
        frame_size(self.size)
        _check_number(self, "fps")
        _check_number(self, "seconds")
        if not 1 <= self.frames <= 64:
            raise ValueError(f"render --frames must be 1 to 64, got {self.frames}")

    def outputs(self, item: Input, out_dir: Path | None) -> list[Path]:
        return [Path(out_dir, item.rel.with_suffix("." + self.thumbnail))]

    def run_file(self, item: Input, out_dir: Path | None) -> dict[str, Any]:
        import numpy as np

        from bones.render import export
        from bones.render.frames import render_frames
        from bones.render.scene import Scene

        asset = self.load(item)
        clip = next(iter(asset.clips), None)
        scene = Scene(asset, clip)
        end = asset.clips[clip].duration if clip is not None else 0.0
        if self.thumbnail == "gif":
            times = np.arange(0.0, min(end, self.seconds) + 1e-9, 1.0 / self.fps)
        else:
            times = np.linspace(0.0, end, self.frames)
        size = frame_size(self.size)
        (out,) = self.outputs(item, out_dir)
        _write_place(out)
        frames = render_frames(scene, times, size, fps=self.fps)
        try:
            if self.thumbnail == "gif":
                export.write_gif(out, frames, self.fps)
            else:
                export.write_png(out, np.concatenate(list(frames), axis=1))
        finally:
            frames.close()
        return {"output": str(out), "frames": len(times)}


@dataclass(frozen=True)
class RetargetJob(Job):
    """Every clip of each file moved onto the skeleton of `target` with
    :func:`bones.retarget` and written with the target's skeleton and meshes: OUT/REL with
    the target's suffix, or the one `to` names (a format name or suffix, as convert takes).
    reference, root, plant_feet: as :func:`bones.retarget` takes them (reference "tpose",
    "rest" or a frame number)."""

    name: ClassVar[str] = "retarget"
    writes: ClassVar[bool] = True
    target: str = ""
    to: str = ""
    reference: str = "tpose"
    root: str = "scale"
    plant_feet: bool = False

    def __post_init__(self) -> None:
        if not self.target:
            raise ValueError("retarget needs --target FILE: the skeleton bones.retarget moves "
                             "each file's clips onto")
        if not Path(self.target).is_file():
            raise ValueError(f"retarget --target {self.target}: no such file (the skeleton "
                             "bones.retarget moves each file's clips onto)")
        if self.root not in ROOT_MODES:
            raise ValueError(f"retarget --root must be scale, keep or in_place, got "
                             f"{self.root!r}")
        self.reference_pose()
        if self.to:
            ConvertJob(to=self.to)

    def reference_pose(self) -> str | int:
        """`reference` as :func:`bones.retarget` takes it; ValueError for anything else."""
        if self.reference in ("tpose", "rest"):
            return self.reference
        try:
            return int(self.reference)
        except ValueError:
            raise ValueError(f"retarget --reference must be tpose, rest or a frame number, "
                             f"got {self.reference!r}") from None

    def _format(self) -> tuple[str | None, str]:
        """(format name or None for the target's own, output suffix)."""
        if self.to:
            return ConvertJob(to=self.to).target()
        return None, Path(self.target).suffix.lower()

    def outputs(self, item: Input, out_dir: Path | None) -> list[Path]:
        return [Path(out_dir, item.rel.with_suffix(self._format()[1]))]

    def run_file(self, item: Input, out_dir: Path | None) -> dict[str, Any]:
        import bones
        from bones.io.asset import Asset
        from bones.io.registry import save

        asset = self.load(item)
        if not asset.clips:
            raise ValueError(f"{item.path}: the file has no clips to retarget")
        target = _target_asset(self.target, self.strict)
        clips = {name: bones.retarget(clip, asset.skeleton, target.skeleton,
                                      reference=self.reference_pose(), root=self.root,
                                      plant_feet=self.plant_feet)
                 for name, clip in asset.clips.items()}
        (out,) = self.outputs(item, out_dir)
        notes = save(Asset(target.skeleton, clips, list(target.skins),
                           extras=dict(target.extras)), _write_place(out),
                     format=self._format()[0])
        return {"output": str(out), "clips": len(clips),
                "frames": sum(len(c.tracks[0].times) for c in clips.values()),
                "warnings": len(asset.warnings), "notes": _one_line(notes)}


#: The target files read by this process: (path, strict) -> (mtime, asset).
_TARGETS: dict[tuple[str, bool], tuple[float, Asset]] = {}


def _target_asset(path: str, strict: bool) -> Asset:
    """The retarget job's target file, read once per process while it is unchanged."""
    from bones.io.registry import load

    stamp = Path(path).stat().st_mtime
    kept = _TARGETS.get((path, strict))
    if kept is None or kept[0] != stamp:
        kept = _TARGETS[(path, strict)] = (stamp, load(path, strict=strict))
    return kept[1]


def frame_size(text: str) -> tuple[int, int]:
    """'160x120' -> (160, 120), checked by :func:`bones.render.limits.check_size`."""
    from bones.render.limits import check_size

    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise ValueError(f"render --size must be WIDTHxHEIGHT in pixels, e.g. 160x160, got "
                         f"{text!r}") from None
    return check_size((w, h), "render --size")


#: Every job by name.
JOBS: dict[str, type[Job]] = {j.name: j for j in (ConvertJob, FeaturesJob, RenderJob,
                                                   RetargetJob, ValidateJob, InfoJob)}


def make_job(name: str, **options: Any) -> Job:
    """The job called `name` with `options` (its fields); ValueError for an unknown job or
    an option the job does not have, naming the ones it has."""
    cls = JOBS.get(name)
    if cls is None:
        raise ValueError(f"unknown batch job {name!r}; jobs: {', '.join(JOBS)}")
    fields = [f.name for f in dataclasses.fields(cls)]
    unknown = sorted(set(options) - set(fields))
    if unknown:
        raise ValueError(f"the {name} job has no option {unknown[0]!r}; its options: "
                         + ", ".join(fields))
    return cls(**options)
