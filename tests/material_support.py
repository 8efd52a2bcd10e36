"""Small glTF files written by hand for the material tests: quads and cubes with materials,
their buffers as a base64 data URI, and the lighting formula of the renderer evaluated
independently (NumPy) for pixel checks."""

from __future__ import annotations

import base64
import io
import json
from pathlib import Path

import numpy as np
from PIL import Image

#: A unit quad in the z = 0 plane facing +z, counter-clockwise.
QUAD = np.array([[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0]], np.float32)
QUAD_TRIANGLES = np.array([[0, 1, 2], [0, 2, 3]], np.uint32)


def cube(size: float = 1.0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A cube of flat faces: positions (24, 3), normals (24, 3), triangles (12, 3), faces
    counter-clockwise seen from outside."""
    pos, nrm, tri = [], [], []
    for axis in range(3):
        for sign in (1.0, -1.0):
            n = np.zeros(3)
            n[axis] = sign
            u = np.roll(np.eye(3)[axis], 1)
            v = np.cross(n, u)
            base = len(pos)
            for a, b in ((-1, -1), (1, -1), (1, 1), (-1, 1)):
                pos.append((n + a * u + b * v) * size)
                nrm.append(n)
            tri += [[base, base + 1, base + 2], [base, base + 2, base + 3]]
    return (np.array(pos, np.float32), np.array(nrm, np.float32),
            np.array(tri, np.uint32))


def png(rgba: np.ndarray) -> bytes:
    out = io.BytesIO()
    Image.fromarray(np.asarray(rgba, np.uint8), "RGBA").save(out, format="PNG")
    return out.getvalue()


def write_gltf(path: Path, prims: list[dict], materials: list[dict], *,
               images: list[bytes] = (), extensions: tuple[str, ...] = ()) -> Path:
    """A .gltf of one node per primitive (each its own mesh), from primitives given as
    {"POSITION": (V, 3) f4, optional "NORMAL", "TEXCOORD_0", "TEXCOORD_1", "COLOR_0",
    "indices": (T, 3) u4, "material": k}; images embedded in the buffer as PNG."""
    blob = bytearray()
    views, accessors = [], []

    def add(data: bytes) -> int:
        while len(blob) % 4:
            blob.append(0)
        views.append({"buffer": 0, "byteOffset": len(blob), "byteLength": len(data)})
        blob.extend(data)
        return len(views) - 1

    def accessor(a: np.ndarray, kind: str, component: int) -> int:
        acc = {"bufferView": add(np.ascontiguousarray(a).tobytes()), "componentType":
               component, "count": len(a), "type": kind}
        if kind == "VEC3" and component == 5126:
            acc["min"], acc["max"] = a.min(0).tolist(), a.max(0).tolist()
        accessors.append(acc)
        return len(accessors) - 1

    meshes, nodes = [], []
    kinds = {"POSITION": "VEC3", "NORMAL": "VEC3", "TEXCOORD_0": "VEC2", "TEXCOORD_1": "VEC2"}
    for k, prim in enumerate(prims):
        attrs = {}
        for key, value in prim.items():
            if key in kinds or key == "COLOR_0":
                a = np.asarray(value, np.float32)
                kind = kinds.get(key, f"VEC{a.shape[1]}")
                attrs[key] = accessor(a, kind, 5126)
        p = {"attributes": attrs}
        if "indices" in prim:
            p["indices"] = accessor(np.asarray(prim["indices"], np.uint32).reshape(-1),
                                    "SCALAR", 5125)
        if "material" in prim:
            p["material"] = prim["material"]
        meshes.append({"name": f"m{k}", "primitives": [p]})
        nodes.append({"name": f"n{k}", "mesh": k})
    doc = {"asset": {"version": "2.0"}, "scene": 0,
           "scenes": [{"nodes": list(range(len(nodes)))}], "nodes": nodes, "meshes": meshes,
           "materials": materials, "accessors": accessors}
    if images:
        doc["images"] = [{"bufferView": add(b), "mimeType": "image/png"} for b in images]
        doc["textures"] = [{"source": i} for i in range(len(images))]
    if extensions:
        doc["extensionsUsed"] = list(extensions)
    doc["bufferViews"] = views
    doc["buffers"] = [{"byteLength": len(blob), "uri": "data:application/octet-stream;base64,"
                       + base64.b64encode(bytes(blob)).decode()}]
    path.write_text(json.dumps(doc))
    return path


def lit_colour(base, metallic, roughness, normal, light, view, ambient, key, emission=0.0):
    """The renderer's surface formula, evaluated here: RGB (3,) in 0..1 (unclamped) of a
    base colour (3,) under one white directional light of intensity `key` towards `light`
    and uniform `ambient`, seen from direction `view` (all unit vectors)."""
    base = np.asarray(base, np.float64)
    n, to_light, v = (np.asarray(x, np.float64) / np.linalg.norm(x)
                      for x in (normal, light, view))
    h = (to_light + v) / np.linalg.norm(to_light + v)
    ndl, ndh = max(n @ to_light, 0.0), max(n @ h, 0.0)
    a = max(roughness ** 2, 0.02)
    shininess = 2 / a ** 2 - 2
    lobe = ndh ** shininess * (shininess + 8) / 8 * ndl
    f0 = 0.04 * (1 - metallic) + base * metallic
    diffuse = base * 0.96 * (1 - metallic)
    specular = f0 * ((1 - roughness) * lobe + roughness * ndl)
    return (diffuse + f0) * ambient + key * (diffuse * ndl + specular) + emission
