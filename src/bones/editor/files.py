"""Opening and saving documents, the dumps file, and recovery files.

Every write goes through :mod:`bones.io.files` (a temporary file, then a rename), so a
crash in the middle of a save never leaves a truncated file.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from bones.editor.document import Document
from bones.io.asset import Asset
from bones.io.files import write_text_atomic
from bones.io.registry import FORMATS, detect, format_for_suffix, load, save
from bones.io.tutorial import asset as tutorial_asset
from bones.io.tutorial import text as tutorial
from bones.samples import human_skeleton
from bones.skin import Skin

#: Seconds between autosaves of a document with unsaved changes.
AUTOSAVE_INTERVAL = 30.0


def new_document() -> Document:
    """The built-in human, with no file behind it."""
    return Document(human_skeleton())


def open_document(path: str | Path) -> Document:
    """A document read from any supported file.

    A tutorial skeleton file keeps its keyframes exactly; any other file goes through
    :func:`bones.load`, its clip (``"animation"``, or its only one) becoming keyframes at
    every key time (a ``[FRAME]`` dump: one key per frame that moves). FormatError for a
    broken file, ValueError for a 3D skeleton (the editor edits 2D ones).
    """
    p = Path(path)
    fmt = detect(p)
    if fmt.name == "tutorial":
        text = tutorial.read_text(p)
        if not text.lstrip().startswith(tutorial.FRAME_HEADER):
            read = tutorial.parse_skeleton(text, p)
            doc = Document(read.skeleton, keys=read.keys, path=p, format="tutorial")
            doc.warnings = list(read.warnings)
            return doc
    asset = load(p)
    if asset.skeleton.dim != 2:
        raise ValueError(f"{p}: the editor edits 2D skeletons; this one is "
                         f"{asset.skeleton.dim}D")
    keys, notes = tutorial_asset.asset_keys(asset)
    doc = Document(asset.skeleton, keys=keys, path=p, format=fmt.name, skins=asset.skins)
    doc.warnings = [*asset.warnings, *notes]
    return doc


def attach_mesh(doc: Document, path: str | Path) -> None:
    """Add the tutorial's weighted mesh file at `path` to the document's skins, bound at the
    skeleton's setup pose (FormatError naming the file and line for a broken one)."""
    mesh = tutorial.read_mesh(path, doc.skeleton)
    doc.skins.append(Skin.from_tutorial_mesh(mesh, doc.skeleton, name=Path(path).name))


def format_for(path: Path) -> str:
    """The name of the writable format a path's suffix asks for, from the io registry."""
    fmt = format_for_suffix(path)
    if fmt is None or fmt.write is None:
        raise ValueError(f"cannot save as {path.suffix!r}; writable: " + ", ".join(
            f"{f.name} ({' '.join(f.suffixes)})" for f in FORMATS if f.write))
    return fmt.name


def save_document(doc: Document, path: str | Path | None = None) -> list[str]:
    """Write the document (the working pose as the setup pose, plus its keyframes) to
    `path` or its own path, in the format the suffix names; returns notes on what the format
    could not hold. The document is marked saved at that path."""
    target = Path(path) if path is not None else doc.path
    if target is None:
        raise ValueError("this document has no file yet: save it under a name (ctrl+shift+s)")
    name = format_for(target)
    asset = as_asset(doc)
    notes = save(asset, target, format=name)
    limits = asset.skeleton.min_angle, asset.skeleton.max_angle
    if name == "tutorial" and any(np.isfinite(a).any() for a in limits):
        notes.append("the tutorial's format holds no angle limits; they were not written")
    doc.mark_saved(target, name)
    return notes


def as_asset(doc: Document) -> Asset:
    """The document as an Asset: the skeleton with the working pose as its setup pose, the
    keyframes as the clip ``"animation"``, and the skins."""
    skeleton = doc.skeleton.with_rest(doc.pose)
    k = doc.keys
    clips = {tutorial_asset.CLIP_NAME: tutorial_asset.clip_from_keys(skeleton, k)} if k else {}
    return Asset(skeleton, clips=clips, skins=doc.skins, source=str(doc.path or ""))


def dumps_path(doc: Document) -> Path:
    """The dumps file beside the skeleton: ``NAME.dumps.txt`` (``human.dumps.txt`` in the
    working directory for the built-in human)."""
    if doc.path is None:
        return Path.cwd() / "human.dumps.txt"
    return doc.path.with_name(doc.path.stem + ".dumps.txt")


def dump_frame(doc: Document) -> tuple[str, Path]:
    """The current frame as a tutorial ``[FRAME]`` dump, appended to the dumps file; returns
    the text and the file's path."""
    target = dumps_path(doc)
    before = target.read_text(encoding="utf-8") if target.exists() else ""
    text = tutorial.format_frames([doc.skeleton.with_rest(doc.pose)], target,
                                  before.count("\n") + 1)
    write_text_atomic(target, before + text)
    return text, target


def recovery_path(doc: Document) -> Path:
    """The recovery file beside the original: ``NAME.recovery.json`` in the native format,
    which keeps everything exactly (``human.recovery.json`` in the working directory for the
    built-in human)."""
    if doc.path is None:
        return Path.cwd() / "human.recovery.json"
    return doc.path.with_name(doc.path.stem + ".recovery.json")


def write_recovery(doc: Document) -> Path:
    """Write the document to its recovery file (not marking it saved)."""
    target = recovery_path(doc)
    save(as_asset(doc), target, format="native")
    return target


class Autosaver:
    """Writes a document with unsaved changes to its recovery file every `interval` seconds,
    and at once on a crash path (:meth:`save_now`).

    `document` returns the document to save (the editor may have opened another one);
    `clock` returns seconds (``time.monotonic`` by default).
    """

    def __init__(self, document: Callable[[], Document], interval: float = AUTOSAVE_INTERVAL,
                 clock: Callable[[], float] = time.monotonic) -> None:
        self.document = document
        self.interval = interval
        self.clock = clock
        self.last = clock()
        self.written: Path | None = None

    def tick(self) -> Path | None:
        """Autosave when the interval has passed and there are unsaved changes; the path
        written, or None."""
        now = self.clock()
        if now - self.last < self.interval:
            return None
        self.last = now
        return self.save_now() if self.document().dirty else None

    def save_now(self) -> Path:
        """Write the recovery file now."""
        self.written = write_recovery(self.document())
        return self.written

    def discard(self) -> None:
        """Remove the recovery file of this document, and the one last written if that was
        elsewhere (before a save under a new name), after a clean exit or a save."""
        for target in {recovery_path(self.document()), self.written} - {None}:
            target.unlink(missing_ok=True)
        self.written = None
