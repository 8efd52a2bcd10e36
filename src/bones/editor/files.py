"""Opening and saving documents, the dumps file, and recovery files.

Saves and recovery files go through :mod:`bones.io.files` (a temporary file, then a rename),
so a crash in the middle of one never leaves a truncated file. Dumps are appended to their
file under a lock (:func:`append_locked`), so two editors dumping to one file lose nothing.

A document's side files (recovery, dumps) sit beside its file and are named after the whole
file name, suffix included (``walk.txt.recovery.json``, ``walk.txt.dumps.txt``: ``walk.json``
has its own), with the file's read and write permissions (a private 0600 file's recovery is
0600 too). The built-in human, with no file, keeps them in the user's cache folder
(:func:`cache_dir`).
"""

from __future__ import annotations

import contextlib
import fcntl
import os
import time
from collections.abc import Callable, Iterator
from pathlib import Path

from bones.editor.document import Document
from bones.io.asset import Asset
from bones.io.native import physics as physics_files
from bones.io.registry import FORMATS, detect, format_for_suffix, load, save
from bones.io.tutorial import asset as tutorial_asset
from bones.io.tutorial import text as tutorial
from bones.samples import human_skeleton
from bones.skin import Skin

#: Seconds between autosaves of a document with unsaved changes.
AUTOSAVE_INTERVAL = 30.0
#: What the side files of a document are called after its file's name.
RECOVERY_SUFFIX = ".recovery.json"
DUMPS_SUFFIX = ".dumps.txt"
#: The file name the built-in human's side files are called after, in :func:`cache_dir`.
BUILT_IN_NAME = "human"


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
    doc.physics_settings = physics_files.settings_of(asset)
    doc.slots, doc.atlas, doc.constraints = asset.slots, asset.atlas, list(asset.constraints)
    if asset.clips:
        doc.morph_tracks = asset.clips[tutorial_asset.written_clip_name(asset)].morph_tracks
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
    doc.mark_saved(target, name)
    return notes


def as_asset(doc: Document) -> Asset:
    """The document as an Asset: the skeleton with the working pose as its setup pose, the
    keyframes as the clip ``"animation"``, the skins, the slot layer, atlas and IK constraints
    the file had, and its physics settings."""
    skeleton = doc.skeleton.with_rest(doc.pose)
    k = doc.keys
    clips = ({tutorial_asset.CLIP_NAME: tutorial_asset.clip_from_keys(
        skeleton, k, morph_tracks=doc.morph_tracks)} if k or doc.morph_tracks else {})
    asset = Asset(skeleton, clips=clips, skins=doc.skins, source=str(doc.path or ""),
                  slots=doc.slots, atlas=doc.atlas, constraints=list(doc.constraints))
    physics_files.attach(asset, doc.physics_settings)
    return asset


def cache_dir() -> Path:
    """The user's cache folder for bones: ``$XDG_CACHE_HOME/bones``, or ``~/.cache/bones``
    where that is unset or not an absolute path (as the XDG base directory rules say)."""
    base = os.environ.get("XDG_CACHE_HOME", "")
    root = Path(base) if base and os.path.isabs(base) else Path.home() / ".cache"
    return root / "bones"


def side_path(doc: Document, suffix: str) -> Path:
    """The file called after the document's file with `suffix` added to its whole name,
    beside it (``BUILT_IN_NAME + suffix`` in :func:`cache_dir` for the built-in human)."""
    if doc.path is None:
        return cache_dir() / (BUILT_IN_NAME + suffix)
    return doc.path.with_name(doc.path.name + suffix)


def source_mode(doc: Document) -> int | None:
    """The permission bits the document's side files get: its file's read and write bits,
    always with the owner's (so the editor can write them again); None for a document with
    no file on disk (the side files then get the usual bits of a new file)."""
    if doc.path is None:
        return None
    try:
        return (doc.path.stat().st_mode & 0o666) | 0o600
    except FileNotFoundError:
        return None


def _prepare(target: Path, mode: int | None) -> bool:
    """Make the folder of a side file (private, 0700, where it is made: the cache folder)
    and give an existing `target` the bits `mode`, or create it empty with exactly those
    bits, before anything is written into it; whether it was created."""
    target.parent.mkdir(mode=0o700, parents=True, exist_ok=True)
    if mode is None:
        return False
    try:
        fd = os.open(target, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    except FileExistsError:
        os.chmod(target, mode)
        return False
    try:
        os.fchmod(fd, mode)
    finally:
        os.close(fd)
    return True


def dumps_path(doc: Document) -> Path:
    """The dumps file: ``NAME.dumps.txt`` beside the file ``NAME`` (``human.dumps.txt`` in
    :func:`cache_dir` for the built-in human)."""
    return side_path(doc, DUMPS_SUFFIX)


def dump_frame(doc: Document) -> tuple[str, Path]:
    """The current frame as a tutorial ``[FRAME]`` dump, appended to the dumps file; returns
    the text and the file's path."""
    target = dumps_path(doc)
    frame = doc.skeleton.with_rest(doc.pose)
    with append_locked(target, source_mode(doc)) as (existing, append):
        lead = "\n" if existing and not existing.endswith(b"\n") else ""
        text = tutorial.format_frames([frame], target, existing.count(b"\n") + len(lead) + 1)
        append(lead + text)
    return text, target


@contextlib.contextmanager
def append_locked(target: Path, mode: int | None = None
                  ) -> Iterator[tuple[bytes, Callable[[str], None]]]:
    """Hold an exclusive lock on the file `target` (made with the permission bits `mode`,
    or the usual ones for None, where it does not exist) and give (its bytes so far, a
    function that appends UTF-8 text to it). The file is opened with O_APPEND and locked
    with ``flock`` (POSIX), so writers in other processes or in this one
    wait their turn and every append lands whole at the end; appends are flushed to disk
    before the lock is let go."""
    _prepare(target, mode)
    fd = os.open(target, os.O_RDWR | os.O_APPEND | os.O_CREAT, 0o666)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)
        existing = _read_all(fd)

        def append(text: str) -> None:
            data = memoryview(text.encode("utf-8"))
            while data:
                data = data[os.write(fd, data):]

        yield existing, append
        os.fsync(fd)
    finally:
        os.close(fd)        # closing the file lets the lock go


def _read_all(fd: int) -> bytes:
    """Every byte of the open file `fd`, read from its start without moving its offset."""
    chunks, offset = [], 0
    while chunk := os.pread(fd, 1 << 20, offset):
        chunks.append(chunk)
        offset += len(chunk)
    return b"".join(chunks)


def recovery_path(doc: Document) -> Path:
    """The recovery file: ``NAME.recovery.json`` beside the file ``NAME``, in the native
    format, which keeps everything exactly (``human.recovery.json`` in :func:`cache_dir` for
    the built-in human)."""
    return side_path(doc, RECOVERY_SUFFIX)


def write_recovery(doc: Document) -> Path:
    """Write the document to its recovery file (not marking it saved), with its file's
    permission bits (see :func:`source_mode`) from the first byte on."""
    target = recovery_path(doc)
    created = _prepare(target, source_mode(doc))
    try:
        save(as_asset(doc), target, format="native")
    except BaseException:
        if created:
            target.unlink(missing_ok=True)
        raise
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
