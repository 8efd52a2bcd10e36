"""One animated channel of one bone: key times, key values and a curve per key segment."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from bones.anim import curves

#: Channel name -> (pose field, first component, width in 2D, width in 3D); width 0 means
#: the channel does not exist in that dimension.
CHANNELS: dict[str, tuple[str, int, int, int]] = {
    "angle": ("rotation", 0, 1, 0),
    "rotation": ("rotation", 0, 0, 4),
    "length": ("length", 0, 1, 1),
    "translation": ("translation", 0, 2, 3),
    "x": ("translation", 0, 1, 1),
    "y": ("translation", 1, 1, 1),
    "z": ("translation", 2, 0, 1),
    "scale": ("scale", 0, 2, 3),
    "scale_x": ("scale", 0, 1, 1),
    "scale_y": ("scale", 1, 1, 1),
    "scale_z": ("scale", 2, 0, 1),
    "shear": ("shear", 0, 2, 0),
    "shear_x": ("shear", 0, 1, 0),
    "shear_y": ("shear", 1, 1, 0),
}

ROTATION_MODES = ("slerp", "nlerp")
#: Curves that need more than the keys: control points (bezier) or tangents.
_EXTRA_CODES = frozenset({curves.BEZIER, curves.HERMITE, curves.SMOOTH})
#: Quaternion keys whose lengths all lie this close to 1 count as unit and are not divided
#: by their lengths (four float64 ulps at 1: what composing unit rotations leaves).
UNIT_SLACK = 4 * float(np.finfo(np.float64).eps)


class Track:
    """Keys of one channel of one bone.

    Parameters
    ----------
    bone: the bone's name (or id) in the clip's skeleton.
    channel: one of :data:`CHANNELS`. 2D: ``angle`` (radians), ``length``, ``x``, ``y``,
        ``translation`` (x, y), ``scale`` (sx, sy), ``scale_x``, ``scale_y``, ``shear``
        (shear_x, shear_y radians, see :class:`bones.Pose`), ``shear_x``, ``shear_y``.
        3D: ``rotation`` (unit quaternion w, x, y, z), ``translation`` (x, y, z), ``scale``
        (sx, sy, sz), ``x``/``y``/``z``, ``scale_x``/``scale_y``/``scale_z``, ``length``.
    times: (K,) seconds, K >= 1, >= 0 and strictly increasing (no duplicates).
    values: (K, C) with C the channel's width ((K,) is accepted for C = 1), finite.
    interpolation: one name of :data:`bones.anim.curves.INTERPOLATIONS` for every segment, or
        a sequence of K-1 names, one per segment (segment k runs from key k to key k+1; a
        sequence of K is accepted, its last entry being unused, as per-key formats write it).
    bezier: (K-1, 4) or (4,) control points (cx1, cy1, cx2, cy2) in normalised time/value for
        the segments whose curve is ``bezier``; required when any is (kept as ``bezier``
        (K-1, 4), None when not given).
    in_tangents, out_tangents: (K, C) value units per second (glTF CUBICSPLINE's a_k and b_k
        as the file stores them; for rotations in (w, x, y, z) order like the values),
        required when any segment is ``hermite``; segment k uses out_tangents[k] and
        in_tangents[k+1]. Kept as
        ``in_tangents``/``out_tangents``, as given (so a Track built again from a track's
        attributes is the same track), with ``smooth`` segments' Catmull-Rom tangents filled
        in; None when no segment is cubic and none were given. :meth:`eval_tangents` gives
        them sign-aligned with ``eval_values``.
    shortest: for an ``angle`` track, interpolate each segment the short way round (the key
        angles are unwrapped: each is moved by a multiple of 2 pi to lie within pi of the one
        before, so the sampled angle is continuous and equals the key value modulo 2 pi).
        False (the default, as the tutorial does) interpolates the literal values.
    rotation: ``slerp`` (the default: constant angular speed, the glTF rule for LINEAR
        rotations and SciPy's Slerp; each segment's arc is computed when the clip is packed,
        so it samples at nlerp's cost or less) or ``nlerp`` (ozz-animation's choice: the
        normalised lerp, not constant speed) for a ``rotation`` track.
        Quaternion keys always take the short way: each key is sign-aligned with the one
        before (q and -q are one rotation) before interpolation, except across
        ``hermite`` segments, whose tangents refer to the keys as given (a key flipped with
        the ones before it flips its tangents too); hermite results are normalised.

    Before its first key a track holds the first value, after its last key the last value.
    Bad input raises ValueError naming the bone, the channel and the key.
    """

    __slots__ = ("bezier", "bone", "channel", "codes", "eval_values", "in_tangents",
                 "out_tangents", "rotation", "shortest", "times", "values")

    def __init__(self, bone: str | int, channel: str, times: ArrayLike, values: ArrayLike,
                 interpolation: str | Sequence[str] = "linear", *,
                 bezier: ArrayLike | None = None, in_tangents: ArrayLike | None = None,
                 out_tangents: ArrayLike | None = None, shortest: bool = False,
                 rotation: str = "slerp") -> None:
        self.bone = bone
        self.channel = channel
        where = f"bone {bone!r} channel {channel!r}"
        if channel not in CHANNELS:
            raise ValueError(f"{where}: unknown channel; known: {', '.join(CHANNELS)}")
        self.times = _times(times, where)
        k = len(self.times)
        self.values = _values(values, k, where)
        width = self.values.shape[1]
        if channel == "rotation" and width != 4:
            raise ValueError(f"{where}: rotation values are quaternions (K, 4), got width {width}")
        self.codes = _codes(interpolation, k, where)
        # One plain curve for every segment and nothing more given: no control points or
        # tangents to check or fill in.
        plain = (isinstance(interpolation, str) and bezier is None and in_tangents is None
                 and out_tangents is None
                 and (k < 2 or int(self.codes[0]) not in _EXTRA_CODES))
        self.bezier = None if plain else _bezier(bezier, self.codes, where)
        if rotation not in ROTATION_MODES:
            raise ValueError(f"{where}: rotation mode must be 'slerp' or 'nlerp', got "
                             f"{rotation!r}")
        self.rotation = rotation
        self.shortest = bool(shortest)
        if self.shortest and channel != "angle":
            raise ValueError(f"{where}: shortest applies to angle tracks only")
        self.eval_values = self._eval_values(where)
        self.in_tangents, self.out_tangents = (None, None) if plain else _tangents(
            self, in_tangents, out_tangents, where)

    @classmethod
    def from_checked(cls, bone: str | int, channel: str, times: NDArray[np.float64],
                     values: NDArray[np.float64],
                     eval_values: NDArray[np.float64] | None = None) -> Track:
        """A linear track from arrays the caller has already checked, taken as they are
        (no copy, no validation): the path for readers that build many tracks at once.

        times: read-only float64 (K,) as :func:`checked_times` returns it (one array may
        be shared by every track of a clip). values: read-only float64 (K, C), finite,
        C the channel's width. eval_values: for a ``rotation`` track, the values as
        :func:`unit_aligned` returns them (the same array when no key changes), else None
        (the values themselves). The result equals ``Track(bone, channel, times, values)``.
        """
        track = cls.__new__(cls)
        track.bone = bone
        track.channel = channel
        track.times = times
        track.values = values
        track.codes = _linear_codes(len(times) - 1)
        track.bezier = track.in_tangents = track.out_tangents = None
        track.rotation = "slerp"
        track.shortest = False
        track.eval_values = values if eval_values is None else eval_values
        return track

    # ----------------------------------------------------------------- derived
    @property
    def interpolation(self) -> tuple[str, ...]:
        """The curve name of every segment, (K-1,)."""
        return tuple(curves.NAMES[c] for c in self.codes)

    @property
    def width(self) -> int:
        """C, the number of components of a value."""
        return self.values.shape[1]

    @property
    def key_count(self) -> int:
        """K, the number of keys."""
        return len(self.times)

    @property
    def is_quaternion(self) -> bool:
        """Whether the values are unit quaternions (w, x, y, z): a ``rotation`` track."""
        return self.channel == "rotation"

    @property
    def nbytes(self) -> int:
        """Bytes of the track's arrays (times, values, curve codes and any control points,
        tangents or interpolation-ready copy of the values)."""
        arrays = [self.times, self.values, self.codes, self.bezier, self.in_tangents,
                  self.out_tangents]
        if self.eval_values is not self.values:
            arrays.append(self.eval_values)
        return sum(a.nbytes for a in arrays if a is not None)

    @property
    def end(self) -> float:
        """The time of the last key, seconds."""
        return float(self.times[-1])

    def __repr__(self) -> str:
        return (f"Track({self.bone!r}, {self.channel!r}, keys={self.key_count}, "
                f"{'/'.join(sorted(set(self.interpolation))) or 'constant'})")

    def eval_tangents(self) -> tuple[NDArray[np.float64] | None, NDArray[np.float64] | None]:
        """(in, out) tangents (K, C) for interpolating ``eval_values``: a quaternion key
        sign-flipped for the short way takes its tangents along."""
        sign = _flip_signs(self)
        if sign is None or self.in_tangents is None:
            return self.in_tangents, self.out_tangents
        return self.in_tangents * sign, self.out_tangents * sign

    def _eval_values(self, where: str) -> NDArray[np.float64]:
        if not (self.is_quaternion or (self.shortest and len(self.values) > 1)):
            return self.values
        if not self.is_quaternion:
            v = self.values.copy()
            v[:, 0] = np.unwrap(v[:, 0])
            v.setflags(write=False)
            return v
        hermite = np.append(self.codes == curves.HERMITE, False)
        if not hermite.any():
            norms = key_lengths(self.values)
            if norms.min() < 1e-12:
                raise ValueError(f"{where} key {int(np.argmax(norms < 1e-12))}: zero quaternion")
            return unit_aligned(self.values, norms)
        v = self.values.copy()
        norms = key_lengths(v)
        if norms.min() < 1e-12:
            raise ValueError(f"{where} key {int(np.argmax(norms < 1e-12))}: zero quaternion")
        v = np.where(hermite[:, None], v, v / norms[:, None])
        if len(v) > 1:
            dots = _dots(v[1:], v[:-1])
            # Flip key k+1 when it points away from key k (sign as already fixed).
            flips = np.where((dots < 0) & ~hermite[:-1], -1.0, 1.0)
            v[1:] *= np.cumprod(flips)[:, None]
        v.setflags(write=False)
        return v


#: The read-only segment codes of the longest linear track made so far, up to
#: :data:`_SHARED_CODES` segments; tracks of linear segments share views of it
#: (:func:`_linear_codes`).
_LINEAR_CODES = np.full(0, curves.LINEAR, dtype=np.int8)
#: The most segments the shared codes hold (bytes, int8): a longer track gets its own.
_SHARED_CODES = 1 << 16


def _linear_codes(segments: int) -> NDArray[np.int8]:
    """Read-only codes (segments,) all :data:`bones.anim.curves.LINEAR`: a view of one array
    shared by every track, grown (never shrunk) to the longest asked for up to
    :data:`_SHARED_CODES`; a new array for a longer track (so that one long track does not
    keep its size alive for all)."""
    global _LINEAR_CODES
    segments = max(segments, 0)
    if segments > _SHARED_CODES:
        codes = np.full(segments, curves.LINEAR, dtype=np.int8)
        codes.setflags(write=False)
        return codes
    if segments > len(_LINEAR_CODES):
        codes = np.full(min(max(segments, 2 * len(_LINEAR_CODES)), _SHARED_CODES),
                        curves.LINEAR, dtype=np.int8)
        codes.setflags(write=False)
        _LINEAR_CODES = codes
    return _LINEAR_CODES[:segments]


def _dots(a: NDArray[np.float64], b: NDArray[np.float64]) -> NDArray[np.float64]:
    """Row-wise dot products (...,) of quaternions (..., 4), summed in component order (so a
    batch gives every track the very bits it gets alone)."""
    return a[..., 0] * b[..., 0] + a[..., 1] * b[..., 1] + a[..., 2] * b[..., 2] \
        + a[..., 3] * b[..., 3]


def key_lengths(q: NDArray[np.float64]) -> NDArray[np.float64]:
    """The lengths (..., K) of quaternion keys (..., K, 4), as :func:`unit_aligned` and the
    Track constructor compute them (so that they can be passed on to it)."""
    return np.sqrt(_dots(q, q))


def unit_aligned(q: NDArray[np.float64], norms: NDArray[np.float64] | None = None
                 ) -> NDArray[np.float64]:
    """Quaternion keys (..., K, 4) normalised and sign-aligned along K (each key flipped to
    lie within 90 degrees of the one before), read-only: a ``rotation`` track's
    ``eval_values`` for a whole batch of tracks at once. Keys are left as they are when
    every length is within :data:`UNIT_SLACK` of 1 (dividing would move them by an ulp at
    most), so ``q`` itself comes back (made read-only) when its keys are unit and aligned.
    norms: (..., K) the keys' lengths when already known; none may be zero.
    """
    if norms is None:
        norms = key_lengths(q)
    unit = np.abs(norms - 1.0).max(initial=0.0) <= UNIT_SLACK
    v = q if unit else q / norms[..., None]
    if v.shape[-2] > 1:
        dots = _dots(v[..., 1:, :], v[..., :-1, :])
        if not np.all(dots >= 0):
            if v is q:
                v = q.copy()
            flips = np.cumprod(np.where(dots < 0, -1.0, 1.0), axis=-1)
            v[..., 1:, :] *= flips[..., None]
    v.setflags(write=False)
    return v


def checked_times(times: ArrayLike, where: str = "track") -> NDArray[np.float64]:
    """Key times as a read-only float64 (K,) copy, checked as :class:`Track` checks them
    (K >= 1, finite, >= 0, strictly increasing; ValueError naming `where` and the key)."""
    return _times(times, where)


def _frozen(a: ArrayLike) -> NDArray[np.float64]:
    """`a` as float64: itself when it already is a read-only float64 array (nothing can
    change it through that array), else a copy."""
    if isinstance(a, np.ndarray) and a.dtype == np.float64 and not a.flags.writeable:
        return a
    return np.array(a, dtype=np.float64)


def _times(times: ArrayLike, where: str) -> NDArray[np.float64]:
    t = _frozen(times)
    if t.ndim != 1 or len(t) == 0:
        raise ValueError(f"{where}: times must have shape (K,) with K >= 1, got {t.shape}")
    # Increasing from a first time >= 0 to a finite last one: every time is finite and >= 0.
    if t[0] >= 0 and np.isfinite(t[-1]) and (t[1:] > t[:-1]).all():
        if t.flags.writeable:
            t.setflags(write=False)
        return t
    if not (np.isfinite(t).all() and t.min() >= 0):
        k = int(np.flatnonzero(~np.isfinite(t) | (t < 0))[0])
        raise ValueError(f"{where} key {k}: time {t[k]} must be a finite number of seconds >= 0")
    back = np.flatnonzero(np.diff(t) <= 0)
    if back.size:
        k = int(back[0]) + 1
        what = "duplicates" if t[k] == t[k - 1] else "comes before"
        raise ValueError(f"{where} key {k}: time {t[k]} s {what} key {k - 1}'s time "
                         f"{t[k - 1]} s (keys must be in time order, without duplicates)")
    t.setflags(write=False)
    return t


def _values(values: ArrayLike, k: int, where: str) -> NDArray[np.float64]:
    v = _frozen(values)
    if v.ndim == 1:
        v = v[:, None]
    if v.ndim != 2 or v.shape[0] != k:
        raise ValueError(f"{where}: values must have shape ({k}, C) for {k} key(s), got "
                         f"{v.shape}")
    if not np.isfinite(v).all():
        bad = np.argwhere(~np.isfinite(v))
        raise ValueError(f"{where} key {int(bad[0, 0])}: value {v[tuple(bad[0])]} is not "
                         "finite")
    v.setflags(write=False)
    return v


def _codes(interpolation: str | Sequence[str], k: int, where: str) -> NDArray[np.int8]:
    segments = max(k - 1, 0)
    if isinstance(interpolation, str):
        codes = np.full(segments, curves.code_of(interpolation, where), dtype=np.int8)
    else:
        names = list(interpolation)
        if len(names) == k and k:
            names = names[:-1]
        if len(names) != segments:
            raise ValueError(f"{where}: {len(names)} interpolation name(s) for {segments} "
                             f"segment(s) between {k} key(s)")
        known: dict[str, int] = {}
        codes = np.empty(segments, dtype=np.int8)
        for i, name in enumerate(names):
            code = known.get(name) if isinstance(name, str) else None
            if code is None:
                code = curves.code_of(name, f"{where} key {i}")
                known[name] = code
            codes[i] = code
    codes.setflags(write=False)
    return codes


def _bezier(bezier: ArrayLike | None, codes: NDArray[np.int8], where: str
            ) -> NDArray[np.float64] | None:
    segments = len(codes)
    used = codes == curves.BEZIER
    if bezier is None:
        if used.any():
            raise ValueError(f"{where} key {int(np.flatnonzero(used)[0])}: a bezier segment "
                             "needs control points (cx1, cy1, cx2, cy2)")
        return None
    b = np.array(bezier, dtype=np.float64)
    if b.shape == (4,):
        b = np.tile(b, (segments, 1))
    if b.shape != (segments, 4):
        raise ValueError(f"{where}: bezier must have shape ({segments}, 4) or (4,), got "
                         f"{b.shape}")
    bad = np.flatnonzero(used & (~np.all(np.isfinite(b), axis=1)
                                 | (b[:, 0] < 0) | (b[:, 0] > 1)
                                 | (b[:, 2] < 0) | (b[:, 2] > 1)))
    if bad.size:
        raise ValueError(f"{where} key {int(bad[0])}: bezier control points "
                         f"{b[bad[0]].tolist()} need finite values with cx1, cx2 in [0, 1]")
    b.setflags(write=False)
    return b


def _tangents(track: Track, in_tangents: ArrayLike | None, out_tangents: ArrayLike | None,
              where: str) -> tuple[NDArray[np.float64] | None, NDArray[np.float64] | None]:
    k, width, codes = track.key_count, track.width, track.codes
    hermite = codes == curves.HERMITE
    shape = (k, width)
    smooth = np.flatnonzero(codes == curves.SMOOTH)
    if in_tangents is None or out_tangents is None:
        if hermite.any():
            raise ValueError(f"{where} key {int(np.flatnonzero(hermite)[0])}: a hermite "
                             "segment needs in_tangents and out_tangents of shape (K, C)")
        if not smooth.size:
            return None, None
        t_in, t_out = np.zeros(shape), np.zeros(shape)
    else:
        t_in = _tangent_array(in_tangents, shape, "in_tangents", where)
        t_out = _tangent_array(out_tangents, shape, "out_tangents", where)
    if smooth.size:
        m = _catmull_rom(track.times, track.eval_values)
        sign = _flip_signs(track)
        if sign is not None:  # kept relative to the values as given, like given tangents
            m *= sign
        t_out[smooth] = m[smooth]
        t_in[smooth + 1] = m[smooth + 1]
    t_in.setflags(write=False)
    t_out.setflags(write=False)
    return t_in, t_out


def _flip_signs(track: Track) -> NDArray[np.float64] | None:
    """(K, 1): -1 where a quaternion key was sign-flipped in ``eval_values``, else 1; None
    for other channels."""
    if not track.is_quaternion:
        return None
    dots = np.einsum("ij,ij->i", track.eval_values, track.values)
    return np.where(dots < 0, -1.0, 1.0)[:, None]


def _tangent_array(a: ArrayLike, shape: tuple[int, int], name: str, where: str
                   ) -> NDArray[np.float64]:
    arr = np.array(a, dtype=np.float64)
    if arr.shape != shape and not (shape[1] == 1 and arr.shape == shape[:1]):
        raise ValueError(f"{where}: {name} must have shape {shape}, got {arr.shape}")
    arr = arr.reshape(shape)
    bad = np.argwhere(~np.isfinite(arr))
    if bad.size:
        raise ValueError(f"{where} key {int(bad[0, 0])}: {name} is not finite")
    return arr


def _catmull_rom(t: NDArray[np.float64], v: NDArray[np.float64]) -> NDArray[np.float64]:
    """Finite-difference (Catmull-Rom) tangents (K, C) per second, one-sided at the ends."""
    m = np.empty_like(v)
    m[1:-1] = (v[2:] - v[:-2]) / (t[2:] - t[:-2])[:, None]
    m[0] = (v[1] - v[0]) / (t[1] - t[0])
    m[-1] = (v[-1] - v[-2]) / (t[-1] - t[-2])
    return m
