"""Animation: clips of per-bone key tracks, interpolation curves, sampling by time."""

from bones.anim import curves
from bones.anim.clip import WRAP_MODES, Clip, Event, local_time
from bones.anim.curves import INTERPOLATIONS
from bones.anim.track import CHANNELS, Track

__all__ = ["CHANNELS", "INTERPOLATIONS", "WRAP_MODES", "Clip", "Event", "Track", "curves",
           "local_time"]
