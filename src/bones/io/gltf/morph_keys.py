"""The names under which the morph weights of each glTF mesh instance are kept.

glTF animates weights per node, and one mesh may hang on several nodes (each with its own
weights) while two meshes may share a name, so a mesh's name alone does not say whose
weights a track holds. :func:`morph_keys` gives each node with a mesh one key, used as
:attr:`bones.skin.Morphs.mesh` and :attr:`bones.anim.WeightsTrack.mesh` alike.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Mapping, Sequence


def morph_keys(mesh_of: Mapping[int, int], names: Sequence[object]) -> dict[int, str]:
    """Per node n with a mesh (``mesh_of[n]`` = mesh index m; ``names[m]`` the mesh's name,
    anything but a non-empty string meaning none), the key of its morph weights: the mesh's
    name (``mesh{m}`` where it has none) when that mesh is on node n alone and no other mesh
    has the same name, else ``{name}@node{n}``."""
    base = [n if isinstance(n, str) and n else f"mesh{m}" for m, n in enumerate(names)]
    uses = Counter(mesh_of.values())
    named = Counter(base)
    return {n: base[m] if uses[m] == 1 and named[base[m]] == 1 else f"{base[m]}@node{n}"
            for n, m in mesh_of.items()}
