"""Numba kernel of :func:`bones.skin.slot_geometry.draw_list`: every vertex of a frame's
draw list placed and coloured in one pass."""

from __future__ import annotations

from numba import njit


@njit(cache=True, error_model="numpy")
def place(world, inverse_bind, mesh, bone, weight, points, item, item_slot, item_color,
          slot_color, slot_dark, positions, colors, dark):
    """Positions, colours and dark colours of V vertices.

    world (J, 3, 3) bone world matrices; inverse_bind (M, J, 3, 3) of the frame's M mesh
    skins; per vertex: mesh (V,) its mesh (index into inverse_bind) or -1 for a point in
    its bone's frame, bone/weight (V, K) its influences (weight 0: unused), points (V, 2)
    its bind position (or bone-frame point), item (V,) the drawn item it belongs to. Per
    item: item_slot (I,), item_color (I, 4) the attachment colour. Per slot: slot_color
    (S, 4), slot_dark (S, 3). Writes positions (V, 2) = Σ_k w_k world_k · inverse_bind_k ·
    point (the bind matrix left out for bone-frame points), colors (V, 4) = slot colour ×
    attachment colour, dark (V, 3) = slot dark.
    """
    for v in range(points.shape[0]):
        px, py = points[v, 0], points[v, 1]
        m = mesh[v]
        x = 0.0
        y = 0.0
        for k in range(bone.shape[1]):
            w = weight[v, k]
            if w == 0.0:
                continue
            j = bone[v, k]
            qx, qy = px, py
            if m >= 0:
                qx = inverse_bind[m, j, 0, 0] * px + inverse_bind[m, j, 0, 1] * py \
                    + inverse_bind[m, j, 0, 2]
                qy = inverse_bind[m, j, 1, 0] * px + inverse_bind[m, j, 1, 1] * py \
                    + inverse_bind[m, j, 1, 2]
            x += w * (world[j, 0, 0] * qx + world[j, 0, 1] * qy + world[j, 0, 2])
            y += w * (world[j, 1, 0] * qx + world[j, 1, 1] * qy + world[j, 1, 2])
        positions[v, 0] = x
        positions[v, 1] = y
        i = item[v]
        s = item_slot[i]
        for c in range(4):
            colors[v, c] = slot_color[s, c] * item_color[i, c]
        for c in range(3):
            dark[v, c] = slot_dark[s, c]
