"""`WeightsTrack`: the animated morph target weights of one mesh (a glTF ``weights``
channel), sampled with the glTF rules for STEP, LINEAR and CUBICSPLINE.

Weights are few per mesh (T targets), so sampling is plain NumPy over all times at once.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from bones.anim.track import _frozen as track_frozen
from bones.anim.track import checked_times

#: Interpolations of a weights track, as glTF names them (lower case).
WEIGHT_INTERPOLATIONS = ("step", "linear", "cubicspline")


def _frozen(a: ArrayLike, shape_name: str, where: str, ndim: int) -> NDArray[np.float64]:
    try:
        arr = track_frozen(a)
    except (TypeError, ValueError):
        raise ValueError(f"{where}: {shape_name} must be numbers") from None
    if arr.ndim != ndim:
        raise ValueError(f"{where}: {shape_name} must have {ndim} dimension(s), got shape "
                         f"{arr.shape}")
    if not np.isfinite(arr).all():
        raise ValueError(f"{where}: {shape_name} must be finite")
    arr.setflags(write=False)
    return arr


class WeightsTrack:
    """Keys of the morph target weights of one mesh.

    mesh: the name the weights belong to (a glTF mesh's name: :attr:`bones.skin.Morphs.mesh`
    or, where that is empty, the skin's name).
    times: (K,) seconds, K >= 1, >= 0 and strictly increasing.
    values: (K, T) weights, one row per key, T targets.
    interpolation: ``step`` (key k's weights until key k+1), ``linear``, or ``cubicspline``
        (glTF's cubic Hermite: with h = t_{k+1} - t_k and u the normalised time,
        v = h00 v_k + h10 h b_k + h01 v_{k+1} + h11 h a_{k+1}, h00 = 2u³-3u²+1,
        h10 = u³-2u²+u, h01 = -2u³+3u², h11 = u³-u²).
    in_tangents, out_tangents: (K, T) a_k and b_k in weight per second, required for
        ``cubicspline`` (and only then).

    Before its first key the track holds the first weights, after its last the last ones.
    Bad input raises ValueError naming the mesh.
    """

    __slots__ = ("in_tangents", "interpolation", "mesh", "out_tangents", "times", "values")

    def __init__(self, mesh: str, times: ArrayLike, values: ArrayLike,
                 interpolation: str = "linear", *, in_tangents: ArrayLike | None = None,
                 out_tangents: ArrayLike | None = None) -> None:
        self.mesh = str(mesh)
        where = f"weights of mesh {self.mesh!r}"
        try:
            times = np.asarray(times, dtype=np.float64)
        except (TypeError, ValueError):
            raise ValueError(f"{where}: times must be numbers") from None
        self.times = checked_times(times, where)
        k = len(self.times)
        self.values = _frozen(values, "values", where, 2)
        if len(self.values) != k:
            raise ValueError(f"{where}: {len(self.values)} rows of values for {k} keys")
        if interpolation not in WEIGHT_INTERPOLATIONS:
            raise ValueError(f"{where}: interpolation must be one of "
                             f"{', '.join(WEIGHT_INTERPOLATIONS)}, got {interpolation!r}")
        self.interpolation = interpolation
        cubic = interpolation == "cubicspline"
        if cubic != (in_tangents is not None and out_tangents is not None) or (
                not cubic and (in_tangents is not None or out_tangents is not None)):
            raise ValueError(f"{where}: in_tangents and out_tangents are given for "
                             "cubicspline and only for it")
        self.in_tangents = self.out_tangents = None
        if cubic:
            self.in_tangents = _frozen(in_tangents, "in_tangents", where, 2)
            self.out_tangents = _frozen(out_tangents, "out_tangents", where, 2)
            for name, arr in (("in_tangents", self.in_tangents),
                              ("out_tangents", self.out_tangents)):
                if arr.shape != self.values.shape:
                    raise ValueError(f"{where}: {name} must have the shape of values "
                                     f"{self.values.shape}, got {arr.shape}")

    @property
    def n_targets(self) -> int:
        """T, the number of weights per key."""
        return self.values.shape[1]

    @property
    def key_count(self) -> int:
        """K, the number of keys."""
        return len(self.times)

    @property
    def end(self) -> float:
        """The last key time, seconds."""
        return float(self.times[-1])

    @property
    def nbytes(self) -> int:
        """Bytes of the track's arrays."""
        return sum(a.nbytes for a in (self.times, self.values, self.in_tangents,
                                      self.out_tangents) if a is not None)

    def __repr__(self) -> str:
        return (f"WeightsTrack({self.mesh!r}, {self.key_count} keys of {self.n_targets} "
                f"weights, {self.interpolation})")

    def sample(self, t: ArrayLike) -> NDArray[np.float64]:
        """The weights at times t (...) seconds, (..., T)."""
        t = np.asarray(t, dtype=np.float64)
        times, values = self.times, self.values
        flat = t.reshape(-1)
        if len(times) == 1:
            return np.broadcast_to(values[0], (*t.shape, self.n_targets)).copy()
        k = np.clip(np.searchsorted(times, flat, side="right") - 1, 0, len(times) - 2)
        h = times[k + 1] - times[k]
        u = np.clip((flat - times[k]) / h, 0.0, 1.0)[:, None]
        v0, v1 = values[k], values[k + 1]
        if self.interpolation == "step":
            out = np.where(u >= 1.0, v1, v0)
        elif self.interpolation == "linear":
            out = v0 + (v1 - v0) * u
        else:
            u2, u3 = u * u, u * u * u
            out = ((2 * u3 - 3 * u2 + 1) * v0 + (u3 - 2 * u2 + u) * h[:, None]
                   * self.out_tangents[k] + (3 * u2 - 2 * u3) * v1
                   + (u3 - u2) * h[:, None] * self.in_tangents[k + 1])
        return out.reshape(*t.shape, self.n_targets)
