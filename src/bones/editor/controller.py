"""The editor's controller: keys and mouse to document commands, prompts, status and help.

It knows nothing of pygame or OpenGL: the window hands it key names as ``pygame.key.name``
spells them ("n", "left", "page up", "["), typed text, and mouse positions in window pixels.
Everything here runs, and is tested, without a display.
"""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TextIO

import numpy as np

from bones.editor import adapters, skin_overlay
from bones.editor.document import Document
from bones.editor.files import Autosaver, dump_frame, open_document, save_document
from bones.editor.physics import EditorPhysics
from bones.editor.view import View, pick
from bones.errors import FormatError
from bones.pose.fk import heads, tails
from bones.pose.pose import Pose
from bones.skeleton.skeleton import INHERIT_TRANSLATION, SPINE_INHERIT

#: The tutorial's steps: 0.1 rad per left / right press, 0.1 length per up / down press.
ANGLE_STEP = 0.1
LENGTH_STEP = 0.1
#: Shift multiplies the keyboard steps by this.
COARSE = 5.0
#: Dragging a bone with shift held snaps its angle to multiples of this (15°).
SNAP = math.pi / 12
#: Pixels within which the mouse grabs a tip or a bone.
GRAB_PIXELS = 6.0
#: Height in pixels of the timeline strip along the bottom of the window.
TIMELINE_HEIGHT = 28


@dataclass(frozen=True)
class Binding:
    """Keys (pygame key names), whether ctrl is held, what the help overlay says, and the
    controller method it calls with the shift state."""

    keys: tuple[str, ...]
    ctrl: bool
    label: str
    text: str
    action: str


BINDINGS: tuple[Binding, ...] = (
    Binding(("n",), False, "n / p", "select the next / previous bone in tree order", "next_bone"),
    Binding(("p",), False, "", "", "previous_bone"),
    Binding(("left",), False, "left / right",
            f"rotate the bone {ANGLE_STEP} rad counter-clockwise / clockwise within its limits "
            f"(shift: {ANGLE_STEP * COARSE:g})", "rotate_left"),
    Binding(("right",), False, "", "", "rotate_right"),
    Binding(("up",), False, "up / down",
            f"lengthen / shorten the bone by {LENGTH_STEP} (shift: {LENGTH_STEP * COARSE:g}), "
            "never below 0", "lengthen"),
    Binding(("down",), False, "", "", "shorten"),
    Binding(("d",), False, "d", "print the frame as a [FRAME] dump and append it to the dumps "
            "file", "dump"),
    Binding(("a", "space"), False, "a / space", "start / stop the animation", "toggle_play"),
    Binding((",",), False, ", / .", "scrub one frame back / forward (shift: 10 frames)",
            "step_back"),
    Binding((".",), False, "", "", "step_forward"),
    Binding(("home",), False, "home / end", "go to the start / end of the timeline",
            "to_start"),
    Binding(("end",), False, "", "", "to_end"),
    Binding(("l",), False, "l", "loop on / off", "toggle_loop"),
    Binding(("-",), False, "- / =", "play slower / faster (0.1x to 4x)", "slower"),
    Binding(("=",), False, "", "", "faster"),
    Binding(("k", "insert"), False, "k / insert",
            "insert a key for the bone at this time (shift: for all bones)", "insert_key"),
    Binding(("x", "delete"), False, "x / delete",
            "delete the bone's key at this time (shift: all bones' keys)", "delete_key"),
    Binding(("page up",), False, "page up / page down",
            "move the bone's key at this time one frame earlier / later (shift: all bones')",
            "key_earlier"),
    Binding(("page down",), False, "", "", "key_later"),
    Binding(("[",), False, "[ / ]", "set the bone's min / max angle limit to its angle",
            "limit_min"),
    Binding(("]",), False, "", "", "limit_max"),
    Binding(("\\",), False, "\\", "clear the bone's angle limits", "clear_limits"),
    Binding(("i",), False, "i / t", "inherit: next Spine mode (normal, onlyTranslation, "
            "noRotationOrReflection, noScale, noScaleOrReflection) / translation on or off",
            "cycle_inherit"),
    Binding(("t",), False, "", "", "toggle_inherit_translation"),
    Binding(("u",), False, "u / j", f"shear the bone's x axis by +/- {ANGLE_STEP} rad "
            f"(shift: {ANGLE_STEP * COARSE:g})", "shear_x_more"),
    Binding(("j",), False, "", "", "shear_x_less"),
    Binding(("e",), False, "e / r", f"shear the bone's y axis by +/- {ANGLE_STEP} rad "
            f"(shift: {ANGLE_STEP * COARSE:g})", "shear_y_more"),
    Binding(("r",), False, "", "", "shear_y_less"),
    Binding(("o",), False, "o", "onion skins on / off (the poses at the nearest keys)",
            "toggle_onion"),
    Binding(("s",), False, "s", "skin: off, rigid quads, joint fill, weighted mesh (when the "
            "file has one)", "toggle_skin"),
    Binding(("f",), False, "f", "frame the puppet in the window", "frame_all"),
    Binding(("g",), False, "g", "physics on / off: bones stop at the wall (drag its line to "
            "move it) and at the file's colliders; touches are marked", "toggle_physics"),
    Binding(("h", "f1"), False, "h / f1", "this help on / off", "toggle_help"),
    Binding(("z",), True, "ctrl+z / ctrl+y", "undo / redo (ctrl+shift+z: redo)", "undo"),
    Binding(("y",), True, "", "", "redo"),
    Binding(("s",), True, "ctrl+s", "save (shift: save as; .txt tutorial, .json native)",
            "save"),
    Binding(("o",), True, "ctrl+o", "open another file", "open"),
    Binding(("escape",), False, "escape / ctrl+q", "quit (asks first when there are unsaved "
            "changes)", "quit"),
    Binding(("q",), True, "", "", "quit"),
)

MOUSE_HELP = (
    ("left click", "on empty space: move the puppet there (drag to keep moving it)"),
    ("left drag a bone", "select it and turn it with the mouse about its head (shift: 15° "
                         "steps); a click just selects"),
    ("left drag a tip", "pose the chain with IK so that tip follows the mouse"),
    ("left drag the wall", "with physics on: move the wall"),
    ("timeline strip", "click or drag to scrub"),
    ("mouse wheel", "zoom"),
    ("right / middle drag", "pan"),
)


@dataclass
class Prompt:
    """A line of text being typed: its label, the text so far, and what Enter does."""

    label: str
    text: str
    enter: Callable[[str], None]


@dataclass
class Confirm:
    """A yes / no / cancel question before an action that would lose unsaved changes."""

    question: str
    then: Callable[[], None]


class Controller:
    """Turns input into edits of `doc`, viewed through `view`.

    running goes False when the editor should close; message is the last thing to tell the
    user (error True when it is an error, such as a broken file's FormatError); prompt and
    confirm are the open text prompt or question, if any.
    """

    def __init__(self, doc: Document, view: View | None = None, out: TextIO | None = None,
                 clock: Callable[[], float] | None = None) -> None:
        self.doc = doc
        self.view = view or View()
        self.out = out or sys.stdout
        self.running = True
        self.message = ""
        self.error = False
        self.prompt: Prompt | None = None
        self.confirm: Confirm | None = None
        self.help_visible = False
        self.onion = False
        self.skin_mode = skin_overlay.OFF
        self.autosaver = Autosaver(lambda: self.doc, clock=clock or time.monotonic)
        self._drag: str | None = None
        self._skip_text: str | None = None
        self._drag_bone = -1
        self._grab: tuple[float, float] = (0.0, 0.0)
        self._wanted = 0.0
        #: The physics toggle's state (None until first switched on), see :meth:`shown_pose`.
        self.physics: EditorPhysics | None = None

    # ----------------------------------------------------------------- messages
    def tell(self, message: str, error: bool = False) -> None:
        self.message, self.error = message, error

    def _guarded(self, action: Callable[[], None]) -> None:
        try:
            action()
        except (FormatError, ValueError, KeyError, OSError) as e:
            text = e.args[0] if isinstance(e, KeyError) and e.args else str(e)
            self.tell(f"error: {text}", error=True)

    # ----------------------------------------------------------------- keyboard
    def key(self, name: str, shift: bool = False, ctrl: bool = False) -> None:
        """A key press, named as ``pygame.key.name`` names it."""
        had_prompt = self.prompt is not None
        self._key(name, shift, ctrl)
        # the key that opens a prompt (y in a question) also arrives as typed text: not for it
        self._skip_text = name if self.prompt is not None and not had_prompt else None

    def _key(self, name: str, shift: bool, ctrl: bool) -> None:
        if self.confirm is not None:
            self._confirm_key(name)
            return
        if self.prompt is not None:
            self._prompt_key(name)
            return
        for b in BINDINGS:
            if name in b.keys and b.ctrl == ctrl:
                self._guarded(lambda b=b: getattr(self, b.action)(shift))
                return

    def text(self, typed: str) -> None:
        """Text typed while a prompt is open."""
        skip, self._skip_text = self._skip_text, None
        if self.prompt is not None and typed.lower() != skip:
            self.prompt.text += typed

    def _prompt_key(self, name: str) -> None:
        prompt = self.prompt
        assert prompt is not None
        if name == "escape":
            self.prompt = None
        elif name == "backspace":
            prompt.text = prompt.text[:-1]
        elif name in ("return", "enter"):
            self.prompt = None
            self._guarded(lambda: prompt.enter(prompt.text.strip()))

    def _confirm_key(self, name: str) -> None:
        confirm = self.confirm
        assert confirm is not None
        if name == "y":
            self.confirm = None
            self._save_then(confirm.then)
        elif name == "n":
            self.confirm = None
            self._guarded(confirm.then)
        elif name == "escape":
            self.confirm = None
            self.tell("cancelled")

    def _unless_unsaved(self, what: str, action: Callable[[], None]) -> None:
        if self.doc.dirty:
            self.confirm = Confirm(f"Unsaved changes. Save before you {what}? y: save, "
                                   "n: don't save, escape: cancel", action)
        else:
            self._guarded(action)

    # ----------------------------------------------------------------- selection and posing
    def next_bone(self, shift: bool) -> None:
        self.doc.select_step(1)

    def previous_bone(self, shift: bool) -> None:
        self.doc.select_step(-1)

    def _step(self, base: float, shift: bool) -> float:
        return base * COARSE if shift else base

    def rotate_left(self, shift: bool) -> None:
        self.doc.rotate_selected(self._step(ANGLE_STEP, shift))

    def rotate_right(self, shift: bool) -> None:
        self.doc.rotate_selected(-self._step(ANGLE_STEP, shift))

    def lengthen(self, shift: bool) -> None:
        self.doc.change_length(self._step(LENGTH_STEP, shift))

    def shorten(self, shift: bool) -> None:
        self.doc.change_length(-self._step(LENGTH_STEP, shift))

    def limit_min(self, shift: bool) -> None:
        self.doc.limit_here("min")

    def limit_max(self, shift: bool) -> None:
        self.doc.limit_here("max")

    def clear_limits(self, shift: bool) -> None:
        self.doc.clear_limits()

    def cycle_inherit(self, shift: bool) -> None:
        self.doc.cycle_inherit()

    def toggle_inherit_translation(self, shift: bool) -> None:
        self.doc.toggle_inherit_bit(INHERIT_TRANSLATION)

    def shear_x_more(self, shift: bool) -> None:
        self.doc.change_shear(0, self._step(ANGLE_STEP, shift))

    def shear_x_less(self, shift: bool) -> None:
        self.doc.change_shear(0, -self._step(ANGLE_STEP, shift))

    def shear_y_more(self, shift: bool) -> None:
        self.doc.change_shear(1, self._step(ANGLE_STEP, shift))

    def shear_y_less(self, shift: bool) -> None:
        self.doc.change_shear(1, -self._step(ANGLE_STEP, shift))

    def dump(self, shift: bool) -> None:
        text, path = dump_frame(self.doc)
        self.out.write(text)
        self.out.flush()
        self.tell(f"dumped the frame to {path}")

    # ----------------------------------------------------------------- timeline
    def _timed(self, change: Callable[[], None]) -> None:
        change()
        self.doc.show_time()

    def toggle_play(self, shift: bool) -> None:
        self.doc.timeline.toggle(self.doc.duration)
        if self.doc.timeline.playing and self.doc.duration <= 0:
            self.tell("nothing to play: insert keys first (k)")

    def step_back(self, shift: bool) -> None:
        self._timed(lambda: self.doc.timeline.step_by(-10 if shift else -1, self.timeline_end()))

    def step_forward(self, shift: bool) -> None:
        self._timed(lambda: self.doc.timeline.step_by(10 if shift else 1, self.timeline_end()))

    def timeline_end(self) -> float:
        """How far scrubbing goes: past the last key by a second, to make room for new keys."""
        return self.doc.duration + 1.0

    def to_start(self, shift: bool) -> None:
        self._timed(lambda: self.doc.timeline.scrub(0.0, self.timeline_end()))

    def to_end(self, shift: bool) -> None:
        self._timed(lambda: self.doc.timeline.scrub(self.doc.duration, self.timeline_end()))

    def toggle_loop(self, shift: bool) -> None:
        self.doc.timeline.loop = not self.doc.timeline.loop

    def slower(self, shift: bool) -> None:
        self.doc.timeline.slower()

    def faster(self, shift: bool) -> None:
        self.doc.timeline.faster()

    def insert_key(self, shift: bool) -> None:
        self.doc.insert_key(all_bones=shift)

    def delete_key(self, shift: bool) -> None:
        self.doc.delete_key(all_bones=shift)

    def key_earlier(self, shift: bool) -> None:
        self.doc.move_key(-round(1000 * self.doc.timeline.step), all_bones=shift)

    def key_later(self, shift: bool) -> None:
        self.doc.move_key(round(1000 * self.doc.timeline.step), all_bones=shift)

    def toggle_onion(self, shift: bool) -> None:
        self.onion = not self.onion

    def toggle_skin(self, shift: bool) -> None:
        order = skin_overlay.modes(bool(self.doc.skins))
        at = order.index(self.skin_mode) if self.skin_mode in order else 0
        self.skin_mode = order[(at + 1) % len(order)]
        self.tell(f"skin: {self.skin_mode}")

    def toggle_physics(self, shift: bool) -> None:
        if self.physics is None or self.physics.skeleton is not self.doc.skeleton:
            world = self.doc.world()
            ends = np.concatenate([heads(world), tails(world, self.doc.state.length)])
            reach = float(np.ptp(ends[:, 0]))
            self.physics = EditorPhysics(self.doc.skeleton, float(ends[:, 0].max())
                                         + 0.25 * max(reach, 1.0), _file_colliders(self.doc))
        self.physics.enabled = not self.physics.enabled
        self.tell("physics on: bones stop at the wall (drag it)" if self.physics.enabled
                  else "physics off")

    def physics_on(self) -> bool:
        """Whether the physics toggle is on (for the current skeleton)."""
        return (self.physics is not None and self.physics.enabled
                and self.physics.skeleton is self.doc.skeleton)

    def shown_pose(self) -> Pose:
        """The pose to draw: the document's, kept out of the wall while physics is on."""
        if self.physics_on():
            return self.physics.apply(self.doc.pose)
        return self.doc.pose

    def toggle_help(self, shift: bool) -> None:
        self.help_visible = not self.help_visible

    # ----------------------------------------------------------------- history and files
    def undo(self, shift: bool) -> None:
        if shift:
            self.redo(shift)
            return
        label = self.doc.undo()
        self.tell(f"undid {label}" if label else "nothing to undo")

    def redo(self, shift: bool) -> None:
        label = self.doc.redo()
        self.tell(f"redid {label}" if label else "nothing to redo")

    def save(self, shift: bool) -> None:
        if shift or self.doc.path is None:
            self._ask_path("save as", self._save_to)
        else:
            self._save_to(str(self.doc.path))

    def _ask_path(self, label: str, enter: Callable[[str], None]) -> None:
        start = str(self.doc.path) if self.doc.path else str(Path.cwd() / "human.txt")
        self.prompt = Prompt(label, start, enter)

    def _save_to(self, path: str) -> None:
        notes = save_document(self.doc, path)
        self.autosaver.discard()
        self.tell(f"saved {self.doc.path}" + "".join(f"; {n}" for n in notes))

    def _save_then(self, then: Callable[[], None]) -> None:
        if self.doc.path is None:
            self._ask_path("save as", lambda p: (self._save_to(p), then()))
        else:
            self._guarded(lambda: (self._save_to(str(self.doc.path)), then()))

    def open(self, shift: bool) -> None:
        self._unless_unsaved("open another file",
                             lambda: self._ask_path("open", self.open_file))

    def open_file(self, path: str) -> None:
        """Open `path` in place of the document; a broken file leaves the document as it was
        and shows the error."""
        try:
            doc = open_document(path)
        except (FormatError, ValueError, OSError) as e:
            self.tell(f"cannot open: {e}", error=True)
            return
        self.doc = doc
        self.tell(f"opened {path}" + _warned(doc))

    def quit(self, shift: bool) -> None:
        self._unless_unsaved("quit", self._close)

    def _close(self) -> None:
        self.autosaver.discard()
        self.running = False

    # ----------------------------------------------------------------- mouse
    def press(self, px: float, py: float, shift: bool = False) -> None:
        """Left button down at window pixel (px, py)."""
        if py >= self.view.height - TIMELINE_HEIGHT:
            self._drag = "scrub"
            self.motion(px, py, shift)
            return
        point = self.view.to_world(px, py)
        doc = self.doc
        if self.physics_on() and abs(point[0] - self.physics.wall_x) * self.view.zoom \
                <= GRAB_PIXELS:
            self._drag = "wall"
            return
        hit = pick(doc.world(), doc.state.length, point, GRAB_PIXELS / self.view.zoom,
                   prefer=doc.selected)
        if hit is None:
            self._drag = "move"
            doc.begin_gesture("move puppet")
        elif hit[0] == "tip" and adapters.has_ik():
            self._drag, self._drag_bone = "ik", hit[1]
            doc.select(hit[1])
            doc.begin_gesture("IK drag")
        else:
            if hit[0] == "tip":
                self.tell("IK needs bones.ik; rotating the bone instead")
            self._drag = "rotate"
            doc.select(hit[1])
            doc.begin_gesture("rotate")
            self._grab, self._wanted = point, float(doc.state.rotation[doc.selected])
            return
        self.motion(px, py, shift)

    def motion(self, px: float, py: float, shift: bool = False) -> None:
        """The mouse moved to window pixel (px, py) (with the left button down, if dragging)."""
        if self._drag is None:
            return
        doc = self.doc
        if self._drag == "scrub":
            frac = min(max(px / max(self.view.width, 1), 0.0), 1.0)
            self._timed(lambda: doc.timeline.scrub(frac * self.timeline_end(), self.timeline_end()))
            return
        point = self.view.to_world(px, py)
        if self._drag == "wall":
            self.physics.move_wall(point[0])
            return
        if self._drag == "move":
            doc.move_puppet(point)
        elif self._drag == "rotate":
            # the bone turns as far as the mouse turns about its head; the wanted angle runs
            # on past the limits so that coming back finds the same place
            self._wanted += doc.swept_angle(self._grab, point)
            self._grab = point
            doc.set_angle(round(self._wanted / SNAP) * SNAP if shift else self._wanted)
        elif self._drag == "ik":
            solved = adapters.drag_tip(doc.skeleton, doc.pose, self._drag_bone,
                                       np.asarray(point))
            if solved is not None:
                doc.set_pose(solved[0], "IK drag")
                short = solved[1]
                self.tell(f"IK: the tip stops {short:.2f} short of the mouse (its limits)"
                          if short > 100 * adapters.TOLERANCE else "")

    def release(self, px: float, py: float, shift: bool = False) -> None:
        """Left button up."""
        if self._drag == "wall":
            self.motion(px, py, shift)
        elif self._drag is not None and self._drag != "scrub":
            self.motion(px, py, shift)
            self.doc.end_gesture()
        self._drag = None

    def pan(self, dx: float, dy: float) -> None:
        """Drag the view by (dx, dy) window pixels (y down)."""
        cx, cy = self.view.center
        self.view.center = (cx - dx / self.view.zoom, cy + dy / self.view.zoom)

    def frame_all(self, shift: bool) -> None:
        """Centre and zoom the view on every bone's head and tip."""
        world = self.doc.world()
        points = np.concatenate([heads(world), tails(world, self.doc.state.length)])
        lo, hi = points.min(axis=0), points.max(axis=0)
        usable = (self.view.width - 40, self.view.height - TIMELINE_HEIGHT - 80)
        span = np.maximum(hi - lo, 1e-6)
        self.view.zoom = float(np.clip(min(usable[0] / span[0], usable[1] / span[1]),
                                       0.05, 50.0))
        mid = (lo + hi) / 2
        # the drawing area's centre sits a little above the window's (the timeline strip)
        self.view.center = (float(mid[0]), float(mid[1]) - (TIMELINE_HEIGHT - 30) / 2
                            / self.view.zoom)

    def wheel(self, steps: int) -> None:
        """Mouse wheel: zoom in (steps > 0) or out."""
        self.view.zoom_by(1.1 ** steps)

    # ----------------------------------------------------------------- clock
    def tick(self, dt: float) -> None:
        """Once a frame: playback by `dt` seconds, and the autosave clock."""
        self.doc.tick(dt)
        self._guarded(self.autosaver.tick)

    # ----------------------------------------------------------------- text shown
    def status_line(self) -> str:
        """The file, the selected bone, its angle, limits and length, and the time."""
        return " | ".join(self.status_lines())

    def status_lines(self) -> list[str]:
        """The status line in two parts: the file, the time and the last message; then the
        selected bone, its angle, limits and length."""
        doc = self.doc
        b = doc.selected
        name = str(doc.path) if doc.path else "<built-in human>"
        angle = float(doc.state.rotation[b])
        lo, hi = float(doc.skeleton.min_angle[b]), float(doc.skeleton.max_angle[b])
        tl = doc.timeline
        play = "playing" if tl.playing else "paused"
        first = [f"{name}{' *' if doc.dirty else ''}",
                 f"t {tl.time:.3f}/{doc.duration:.3f} s {play} {tl.speed:g}x "
                 f"loop {'on' if tl.loop else 'off'}"]
        if self.physics_on():
            first.append(f"physics on, wall at x {self.physics.wall_x:.1f}, "
                         f"{len(self.physics.touches)} touching")
        if self.message:
            first.append(self.message)
        shx, shy = (float(v) for v in doc.state.shear[b])
        inherit = inherit_name(int(doc.skeleton.inherit[b]))
        return [" | ".join(first),
                f"{doc.selected_name} angle {angle:+.4f} rad ({math.degrees(angle):+.1f}°) "
                f"limits [{_limit(lo)}, {_limit(hi)}] length {float(doc.state.length[b]):.4f}"
                f" shear {shx:+.3f} {shy:+.3f} inherit {inherit}"]

    def overlay_text(self) -> str | None:
        """The question or prompt to show over the drawing, if one is open."""
        if self.confirm is not None:
            return self.confirm.question
        if self.prompt is not None:
            return f"{self.prompt.label}: {self.prompt.text}_  (return: ok, escape: cancel)"
        return None


def _file_colliders(doc: Document) -> list:
    """The world colliders of the physics settings the document's file carries, if any."""
    settings = doc.physics_settings
    return [] if settings is None else [c for c in settings.world_colliders() if c.dim == 2]


def _warned(doc: Document) -> str:
    """A note on the reader's warnings, for the status line."""
    if not doc.warnings:
        return ""
    return f" ({len(doc.warnings)} warning(s); first: {doc.warnings[0]})"


def inherit_name(bits: int) -> str:
    """Inherit bits as Spine's mode name where one fits, else as the bits' letters
    (t translation, r rotation, s scale, f reflection; "-" for none)."""
    for name, mode in SPINE_INHERIT.items():
        if mode == bits:
            return name
    return "".join(c for c, bit in zip("trsf", (1, 2, 4, 8), strict=True) if bits & bit) or "-"


def _limit(value: float) -> str:
    return "none" if math.isinf(value) else f"{value:+.3f}"


def help_rows() -> list[tuple[str, str]]:
    """The help overlay: (keys, what they do) for every key binding and mouse action."""
    return [(b.label, b.text) for b in BINDINGS if b.label] + list(MOUSE_HELP)


def help_lines() -> list[str]:
    """:func:`help_rows` as text lines."""
    rows = help_rows()
    width = max(len(k) for k, _ in rows)
    return [f"{k:<{width}}  {t}" for k, t in rows]
