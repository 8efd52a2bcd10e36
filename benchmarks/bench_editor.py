"""The editor's costs per frame and per edit, beside the parts it is built on.

Run:  SDL_VIDEODRIVER=offscreen PYTHONPATH=src python benchmarks/bench_editor.py [--frames 200]

Prints, side by side in one run, for the built-in human (16 bones) and a 300-bone chain:
  1. ms per editor frame (playback tick, skin off, bones, limits, timeline strip, status text)
     beside ms for the renderer's draw_bones alone in the same window: the editor's overhead;
  2. µs per undoable edit (Document.rotate_selected: the pose edit plus its snapshot and
     history entry) beside the bare bones.rotate it wraps, and µs per undo.
"""

from __future__ import annotations

import argparse
import os
import time

os.environ.setdefault("SDL_VIDEODRIVER", "offscreen")
os.environ.setdefault("SDL_AUDIODRIVER", "dummy")

import bones
from bones.editor.controller import Controller
from bones.editor.document import Document
from bones.editor.draw import draw
from bones.editor.view import View
from bones.editor.window import EditorWindow
from bones.samples import human_skeleton


def chain(n: int) -> bones.Skeleton:
    b = bones.SkeletonBuilder(dim=2)
    parent = None
    for i in range(n):
        parent = b.add_bone(f"b{i}", parent, rotation=0.02, length=1.0)
    return b.build()


def per_call(fn, n: int) -> float:
    fn()
    start = time.perf_counter()
    for _ in range(n):
        fn()
    return (time.perf_counter() - start) / n


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=200)
    args = parser.parse_args()
    size = (800, 600)
    win = EditorWindow(Controller(Document(human_skeleton()), View(*size)), size)
    print(f"{'skeleton':<12}{'editor frame':>14}{'draw_bones':>12}{'ratio':>8}"
          f"{'edit':>10}{'rotate':>10}{'ratio':>8}{'undo':>9}")
    for label, skel in (("human 16", human_skeleton()), ("chain 300", chain(300))):
        ctl = Controller(Document(skel), View(*size))
        ctl.frame_all(False)
        win.controller = ctl
        cam = ctl.view.camera()

        def editor_frame(ctl=ctl, cam=cam):
            ctl.tick(1 / 60)
            win.renderer.begin(cam, size=size)
            draw(win.renderer, ctl, win.skin)
            win.ctx.finish()

        def bare_frame(skel=skel, cam=cam):
            pose = skel.rest_pose()
            win.renderer.begin(cam, size=size)
            win.renderer.draw_bones(skel, bones.fk(skel, pose), pose.length, selected=0)
            win.ctx.finish()

        t_ed, t_bare = per_call(editor_frame, args.frames), per_call(bare_frame, args.frames)
        doc = ctl.doc
        doc.select(len(skel) // 2)
        t_edit = per_call(lambda doc=doc: doc.rotate_selected(1e-6), 2000)
        pose = doc.pose
        b = doc.selected
        t_rot = per_call(lambda skel=skel, pose=pose, b=b: bones.rotate(skel, pose, b, 1e-6),
                         2000)
        t_undo = per_call(lambda doc=doc: doc.undo(), 1000)
        print(f"{label:<12}{t_ed * 1e3:>11.2f} ms{t_bare * 1e3:>9.2f} ms{t_ed / t_bare:>8.2f}"
              f"{t_edit * 1e6:>7.0f} µs{t_rot * 1e6:>7.0f} µs{t_edit / t_rot:>8.2f}"
              f"{t_undo * 1e6:>6.1f} µs")
    win.close()


if __name__ == "__main__":
    main()
