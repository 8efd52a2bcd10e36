"""The editor's costs per frame and per edit, beside the parts it is built on.

Run:  PYTHONPATH=src python benchmarks/bench_editor.py [--frames 20] [--busy N]
(SDL_VIDEODRIVER=offscreen and SDL_AUDIODRIVER=dummy are set unless already set.)

Prints, side by side in one run, for the built-in human (16 bones) and chains of 300, 1,000
and 5,000 bones, every bone keyed three times, each figure the median (low–high) of three
runs:
  1. playback per frame, the document alone (Document.tick: the clock, the keys sampled,
     the pose stored): with the clip the document keeps between edits of its keys, beside
     the clip rebuilt from the key lists every frame as the editor did before;
  2. a whole editor frame (playback, bones, limits, timeline strip, status text, in an
     offscreen OpenGL window) the same two ways, and the renderer's draw_bones alone;
  3. µs per undoable edit (Document.rotate_selected: the pose edit plus its snapshot and
     history entry) beside the bare bones.rotate it wraps, and µs per undo.
"""

from __future__ import annotations

import argparse
import os

os.environ.setdefault("SDL_VIDEODRIVER", "offscreen")
os.environ.setdefault("SDL_AUDIODRIVER", "dummy")

import numpy as np

import bones
from bones.editor import keys as keyops
from bones.editor.controller import Controller
from bones.editor.document import Document
from bones.editor.history import Snapshot
from bones.editor.view import View
from bones.samples import human_skeleton

from common import busy, header, spread, three_runs

SIZE = (800, 600)
DT = 1 / 60
#: Key times (ms) of every bone.
KEY_TIMES = (0.0, 500.0, 1000.0)


def chain(n: int) -> bones.Skeleton:
    b = bones.SkeletonBuilder(dim=2)
    parent = None
    for i in range(n):
        parent = b.add_bone(f"b{i}", parent, rotation=0.02, length=1.0)
    return b.build()


def keyed(skel: bones.Skeleton) -> Document:
    """A document with every bone keyed at KEY_TIMES, playing and looping."""
    rest = skel.rest_rotation
    keys = {name: np.array([[t, rest[b] + 0.3 * np.sin(b + t), skel.rest_length[b]]
                            for t in KEY_TIMES]) for b, name in enumerate(skel.names)}
    doc = Document(skel, keys=keys)
    doc.timeline.toggle(doc.duration)
    return doc


def rebuilt_tick(doc: Document) -> None:
    """One playback frame as the editor ran it before its clip was kept: the keys copied,
    the clip built from them, sampled, and the state stored with the keys copied again."""
    k = doc.keys
    doc.timeline.advance(DT, keyops.duration_ms(k) / 1000.0)
    pose = keyops.sample(doc.skeleton, doc.pose, k, doc.timeline.time * 1000.0)
    doc.state = Snapshot.of(doc.skeleton, pose, k)


def per_frame(frame, frames: int) -> tuple[float, float, float]:
    """three_runs of `frames` calls of `frame`, per call."""
    med, lo, hi = three_runs(lambda: [frame() for _ in range(frames)], repeat=3)
    return med / frames, lo / frames, hi / frames


def ratio(a: tuple[float, ...], b: tuple[float, ...]) -> str:
    return f"{a[0] / b[0]:.1f}x"


def open_window():
    """The offscreen editor window, or None (saying why) where no OpenGL window opens."""
    try:
        from bones.editor.window import EditorWindow

        return EditorWindow(Controller(Document(human_skeleton()), View(*SIZE)), SIZE)
    except Exception as e:  # pygame.error, moderngl.Error, NoDisplayError
        print(f"no OpenGL window here ({type(e).__name__}: {e}): frame figures left out")
        return None


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=20, help="frames per timed run")
    parser.add_argument("--busy", type=int, default=0,
                        help="busy processes beside the run")
    args = parser.parse_args()
    header("bones edit: playback and edits per frame" + (f", beside {args.busy} busy "
                                                         "processes" if args.busy else ""))
    with busy(args.busy):
        run(args.frames)


def run(frames: int) -> None:
    win = open_window()
    rigs = [("human 16", human_skeleton()), ("chain 300", chain(300)),
            ("chain 1000", chain(1000)), ("chain 5000", chain(5000))]
    print("\n1. playback per frame, document only (ms): kept clip vs clip rebuilt each frame")
    print(f"{'skeleton':<12}{'kept clip':>26}{'rebuilt each frame':>28}{'saved':>8}")
    for label, skel in rigs:
        doc = keyed(skel)
        kept = per_frame(lambda doc=doc: doc.tick(DT), frames)
        rebuilt = per_frame(lambda doc=doc: rebuilt_tick(doc), max(1, frames // 10))
        print(f"{label:<12}{spread(kept, 1e3):>26}{spread(rebuilt, 1e3):>28}"
              f"{ratio(rebuilt, kept):>8}")

    if win is not None:
        print("\n2. whole editor frame (ms): kept clip vs rebuilt each frame; draw_bones alone")
        print(f"{'skeleton':<12}{'editor frame':>26}{'rebuilt each frame':>28}{'saved':>8}"
              f"{'draw_bones':>26}")
        from bones.editor.draw import draw

        for label, skel in rigs:
            ctl = Controller(keyed(skel), View(*SIZE))
            ctl.frame_all(False)
            win.controller = ctl
            cam = ctl.view.camera()

            def editor_frame(ctl=ctl, cam=cam, rebuild=False):
                if rebuild:
                    ctl.doc.keys_revision += 1         # as if the keys had changed
                ctl.tick(DT)
                win.renderer.begin(cam, size=SIZE)
                draw(win.renderer, ctl, win.skin)
                win.ctx.finish()

            def bare_frame(skel=skel, cam=cam):
                pose = skel.rest_pose()
                win.renderer.begin(cam, size=SIZE)
                win.renderer.draw_bones(skel, bones.fk(skel, pose), pose.length, selected=0)
                win.ctx.finish()

            kept = per_frame(editor_frame, frames)
            rebuilt = per_frame(lambda f=editor_frame: f(rebuild=True), max(1, frames // 10))
            bare = per_frame(bare_frame, frames)
            print(f"{label:<12}{spread(kept, 1e3):>26}{spread(rebuilt, 1e3):>28}"
                  f"{ratio(rebuilt, kept):>8}{spread(bare, 1e3):>26}")
        win.close()

    print("\n3. one undoable edit and one undo (µs), beside the bare pose edit")
    print(f"{'skeleton':<12}{'edit':>24}{'bones.rotate':>24}{'ratio':>8}{'undo':>24}")
    for label, skel in rigs[:3]:
        doc = Document(skel)
        doc.select(len(skel) // 2)
        n = 200
        t_edit = per_frame(lambda doc=doc: doc.rotate_selected(1e-6), n)
        pose, b = doc.pose, doc.selected
        t_rot = per_frame(lambda skel=skel, pose=pose, b=b: bones.rotate(skel, pose, b, 1e-6),
                          n)
        for _ in range(doc.history.limit):              # a full history: 12 x 80 undos below
            doc.rotate_selected(1e-6)
        t_undo = per_frame(lambda doc=doc: doc.undo(), 80)
        print(f"{label:<12}{spread(t_edit, 1e6):>24}{spread(t_rot, 1e6):>24}"
              f"{ratio(t_edit, t_rot):>8}{spread(t_undo, 1e6):>24}")


if __name__ == "__main__":
    main()
