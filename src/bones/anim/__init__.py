"""Animation: clips of per-bone key tracks, interpolation curves, sampling by time,
blending, a layered mixer with crossfades and events, and crowds sampled in one call."""

from bones.anim import curves
from bones.anim.blend import add, blend, bone_mask
from bones.anim.clip import WRAP_MODES, Clip, Event, local_time
from bones.anim.crowd import ClipBank
from bones.anim.curves import INTERPOLATIONS
from bones.anim.deform import DeformTrack
from bones.anim.from_poses import clip_from_poses
from bones.anim.mixer import Entry, FiredEvent, Layer, Mixer
from bones.anim.sampler import Sampler
from bones.anim.slot_tracks import SLOT_CHANNELS, DrawOrderTrack, SlotState, SlotTrack
from bones.anim.track import CHANNELS, Track
from bones.anim.weights import WEIGHT_INTERPOLATIONS, WeightsTrack

__all__ = [
           "CHANNELS",
           "INTERPOLATIONS",
           "SLOT_CHANNELS",
           "WEIGHT_INTERPOLATIONS",
           "WRAP_MODES",
           "Clip",
           "ClipBank",
           "DeformTrack",
           "DrawOrderTrack",
           "Entry",
           "Event",
           "FiredEvent",
           "Layer",
           "Mixer",
           "Sampler",
           "SlotState",
           "SlotTrack",
           "Track",
           "WeightsTrack",
           "add",
           "blend",
           "bone_mask",
           "clip_from_poses",
           "curves",
           "local_time",
]
