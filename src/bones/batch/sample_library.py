"""A generated motion library for trying and measuring batches: small BVH files over a mix of
rigs (a spine chain, a biped with feet, an arm with another rotation order), smooth random
motion at 30, 60 or 120 fps, and optionally corrupt files of several kinds."""

from __future__ import annotations

import io
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

_POSITION = ("Xposition", "Yposition", "Zposition")


@dataclass(frozen=True)
class Rig:
    """A BVH hierarchy: joint names, parents (-1 for the root, parent first), offsets (J, 3)
    in centimetres (the root's is zero: its height is in the motion's position channels,
    where every BVH convention agrees), the rotation channel order (the same on every
    joint), end-site offsets by joint and the root's height in the motion."""

    name: str
    names: tuple[str, ...]
    parents: tuple[int, ...]
    offsets: tuple[tuple[float, float, float], ...]
    order: str
    ends: dict[int, tuple[float, float, float]]
    root_height: float

    @property
    def channels(self) -> int:
        """Numbers per frame: 6 for the root, 3 for every other joint."""
        return 3 * len(self.names) + 3

    def hierarchy(self) -> str:
        """The HIERARCHY section."""
        rotation = " ".join(f"{axis}rotation" for axis in self.order)
        lines: list[str] = []

        def joint(i: int, depth: int) -> None:
            pad = "  " * depth
            kind = "ROOT" if self.parents[i] < 0 else "JOINT"
            lines.append(f"{pad}{kind} {self.names[i]}")
            lines.append(f"{pad}{{")
            lines.append(f"{pad}  OFFSET {' '.join(f'{v:g}' for v in self.offsets[i])}")
            channels = (f"6 {' '.join(_POSITION)} {rotation}" if self.parents[i] < 0
                        else f"3 {rotation}")
            lines.append(f"{pad}  CHANNELS {channels}")
            for c in (c for c, p in enumerate(self.parents) if p == i):
                joint(c, depth + 1)
            if i in self.ends:
                lines.extend([f"{pad}  End Site", f"{pad}  {{",
                              f"{pad}    OFFSET {' '.join(f'{v:g}' for v in self.ends[i])}",
                              f"{pad}  }}"])
            lines.append(f"{pad}}}")

        joint(0, 0)
        return "HIERARCHY\n" + "\n".join(lines) + "\n"


RIGS: tuple[Rig, ...] = (
    Rig("chain", ("Hips", "Spine", "Neck", "Head"), (-1, 0, 1, 2),
        ((0, 0, 0), (0, 12, 0), (0, 30, 0), (0, 10, 0)), "ZXY", {3: (0, 15, 0)}, 90.0),
    Rig("biped", ("Hips", "LeftUpLeg", "LeftLeg", "LeftFoot", "RightUpLeg", "RightLeg",
                  "RightFoot", "Spine", "Head"),
        (-1, 0, 1, 2, 0, 4, 5, 0, 7),
        ((0, 0, 0), (9, -5, 0), (0, -43, 0), (0, -42, 0), (-9, -5, 0), (0, -43, 0),
         (0, -42, 0), (0, 10, 0), (0, 50, 0)),
        "ZXY", {3: (0, -5, 12), 6: (0, -5, 12), 8: (0, 20, 0)}, 95.0),
    Rig("arm", ("Shoulder", "Elbow", "Wrist"), (-1, 0, 1),
        ((0, 0, 0), (28, 0, 0), (25, 0, 0)), "XYZ", {2: (8, 0, 0)}, 140.0),
)

#: The kinds of corrupt file :func:`corrupt_bvh` writes.
CORRUPT_KINDS = ("truncated", "bad_number", "short_frame", "no_motion", "empty")


def motion(rig: Rig, frames: int, frame_time: float, rng: np.random.Generator
           ) -> NDArray[np.float64]:
    """(frames, channels) smooth random MOTION values: the root walks along +z at 60 cm/s
    and bobs, every joint swings by a sinusoid of its own (degrees)."""
    t = np.arange(frames)[:, None] * frame_time
    values = np.zeros((frames, rig.channels))
    values[:, 2] = 60.0 * t[:, 0]
    values[:, 1] = rig.root_height + 2.0 * np.sin(2 * np.pi * 1.5 * t[:, 0])
    amp = rng.uniform(2, 35, size=rig.channels - 3)
    freq = rng.uniform(0.3, 2.0, size=rig.channels - 3)
    phase = rng.uniform(0, 2 * np.pi, size=rig.channels - 3)
    values[:, 3:] = amp * np.sin(2 * np.pi * freq * t + phase)
    return values


def bvh_text(rig: Rig, values: NDArray[np.float64], frame_time: float) -> str:
    """A whole BVH file of `rig` playing `values` (frames, channels)."""
    buf = io.StringIO()
    np.savetxt(buf, values, fmt="%.6f")
    return (rig.hierarchy() + f"MOTION\nFrames: {len(values)}\nFrame Time: {frame_time:.8f}\n"
            + buf.getvalue())


def corrupt_bvh(kind: str, good: str) -> str:
    """A broken variant of the BVH text `good`, of one of :data:`CORRUPT_KINDS`."""
    if kind == "truncated":
        return good[: good.index("CHANNELS") + 12]
    if kind == "bad_number":
        head, motion_part = good.split("Frame Time:", 1)
        lines = motion_part.split("\n")
        lines[2] = lines[2].replace(".", "x", 1)
        return head + "Frame Time:" + "\n".join(lines)
    if kind == "short_frame":
        lines = good.rstrip("\n").split("\n")
        lines[-1] = " ".join(lines[-1].split()[:-2])
        return "\n".join(lines) + "\n"
    if kind == "no_motion":
        return good[: good.index("MOTION")]
    if kind == "empty":
        return ""
    raise ValueError(f"unknown corrupt kind {kind!r}; kinds: {', '.join(CORRUPT_KINDS)}")


def write_library(folder: str | Path, good: int, bad: int = 0, *, seed: int = 0,
                  frames: tuple[int, int] = (8, 40), per_folder: int = 50
                  ) -> dict[str, list[Path]]:
    """Write `good` BVH files over :data:`RIGS` (in turn) and `bad` corrupt ones (the kinds in
    turn) below `folder`, `per_folder` to a sub-folder. Returns {"good": paths, "bad": paths}
    and, by rig name, the good paths of each rig."""
    root = Path(folder)
    rng = np.random.default_rng(seed)
    out: dict[str, list[Path]] = {"good": [], "bad": [], **{r.name: [] for r in RIGS}}
    rates = (1 / 30, 1 / 60, 1 / 120)
    for k in range(good + bad):
        rig = RIGS[k % len(RIGS)]
        n = int(rng.integers(frames[0], frames[1] + 1))
        rate = rates[k % len(rates)]
        text = bvh_text(rig, motion(rig, n, rate, rng), rate)
        sub = root / f"part{k // per_folder:03d}"
        sub.mkdir(parents=True, exist_ok=True)
        if k < good:
            path = sub / f"{rig.name}_{k:05d}.bvh"
            out["good"].append(path)
            out[rig.name].append(path)
        else:
            kind = CORRUPT_KINDS[(k - good) % len(CORRUPT_KINDS)]
            path, text = sub / f"bad_{kind}_{k:05d}.bvh", corrupt_bvh(kind, text)
            out["bad"].append(path)
        path.write_text(text)
    return out
