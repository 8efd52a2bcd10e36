"""The timeline's clock: play, pause, scrub, loop and speed, over keys in whole milliseconds."""

from __future__ import annotations

from dataclasses import dataclass

#: The speeds the faster / slower keys step through.
SPEEDS = (0.1, 0.25, 0.5, 1.0, 1.5, 2.0, 3.0, 4.0)
MIN_SPEED, MAX_SPEED = SPEEDS[0], SPEEDS[-1]


@dataclass
class Timeline:
    """Where playback is and how it runs.

    time is in seconds, from 0 to the document's duration; speed multiplies the wall clock
    (0.1 to 4); loop wraps at the end instead of stopping; fps sets the scrub step
    (1/fps s, a whole number of ms at the default 25).
    """

    time: float = 0.0
    playing: bool = False
    loop: bool = True
    speed: float = 1.0
    fps: int = 25

    @property
    def time_ms(self) -> int:
        """The time rounded to the whole millisecond a key inserted now gets."""
        return round(self.time * 1000.0)

    @property
    def step(self) -> float:
        """One scrub step in seconds."""
        return 1.0 / self.fps

    def toggle(self, duration: float) -> None:
        """Start or stop playing; starting at the end of a non-looping timeline rewinds."""
        self.playing = not self.playing
        if self.playing and not self.loop and self.time >= duration:
            self.time = 0.0

    def advance(self, dt: float, duration: float) -> None:
        """Move the time on by `dt` wall-clock seconds times the speed, if playing."""
        if not self.playing:
            return
        if duration <= 0:
            self.time = 0.0
            return
        t = self.time + dt * self.speed
        if t >= duration:
            if self.loop:
                t %= duration
            else:
                t = duration
                self.playing = False
        self.time = t

    def scrub(self, time: float, duration: float) -> None:
        """Jump to `time` seconds, clamped into [0, duration]."""
        self.time = min(max(float(time), 0.0), max(duration, 0.0))

    def step_by(self, frames: int, duration: float) -> None:
        """Move by whole scrub steps, landing on the step grid."""
        self.scrub((round(self.time * self.fps) + frames) / self.fps, duration)

    def set_speed(self, speed: float) -> None:
        """Set the speed, clamped into [0.1, 4]."""
        self.speed = min(max(float(speed), MIN_SPEED), MAX_SPEED)

    def faster(self) -> None:
        """The next speed up in SPEEDS."""
        self.set_speed(next((s for s in SPEEDS if s > self.speed + 1e-9), MAX_SPEED))

    def slower(self) -> None:
        """The next speed down in SPEEDS."""
        self.set_speed(next((s for s in reversed(SPEEDS) if s < self.speed - 1e-9),
                            MIN_SPEED))
