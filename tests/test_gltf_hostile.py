"""Hostile glTF files, each written here: nothing outside the file's folder is opened or
read, memory and time stay bounded, images are decoded only from an allow-list, and every
failure is a FormatError that names the URI and leaks nothing of what lies outside.

Cases that could exhaust the machine run in a child under a 1 GiB address-space cap and a
CPU-time cap (``tests/hostile.py``).
"""

from __future__ import annotations

import base64
import io
import json
import os
import socket
import struct
import subprocess
import warnings
import zlib
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

import bones
from bones.io.gltf import materials as gltf_materials
from hostile import load_capped
from test_gltf_bad import _good

MARKER = b"SECRET-MARKER-7f3a"


def _blob(doc: dict) -> bytes:
    return base64.b64decode(doc["buffers"][0]["uri"].split(",")[1])


@pytest.fixture
def place(tmp_path):
    """(folder the glTF lives in, a secret file beside the folder holding a valid buffer
    and the marker)."""
    folder = tmp_path / "folder"
    folder.mkdir()
    secret = tmp_path / "secret.bin"
    secret.write_bytes(_blob(_good()) + MARKER * 4)
    return folder, secret


def _gltf(folder: Path, uri: str, name: str = "x.gltf", **buffer) -> Path:
    doc = _good()
    doc["buffers"][0] = {"byteLength": len(_blob(doc)), "uri": uri, **buffer}
    path = folder / name
    path.write_text(json.dumps(doc))
    return path


def _refused(path: Path, match: str, **options) -> bones.FormatError:
    with pytest.raises(bones.FormatError, match=match) as e:
        bones.load(path, **options)
    assert e.value.path == str(path)
    assert MARKER.decode() not in str(e.value)
    return e.value


# ----------------------------------------------------------------------------- URIs
@pytest.mark.parametrize(("uri", "why"), [
    ("/etc/passwd", "is an absolute path"),
    ("{secret}", "is an absolute path"),
    ("../secret.bin", "climbs out of the file's folder"),
    ("%2E%2E%2Fsecret.bin", "climbs out of the file's folder"),
    ("%2e%2e/secret.bin", "climbs out of the file's folder"),
    ("..\\secret.bin", "climbs out of the file's folder"),
    ("sub/../../secret.bin", "climbs out of the file's folder"),
    ("/dev/zero", "is an absolute path"),
    ("/proc/self/environ", "is an absolute path"),
    ("file:///etc/passwd", "has a scheme"),
    ("http://example.com/x.bin", "has a scheme"),
    ("C:/x.bin", "has a scheme"),
    ("x\0.bin", "holds a NUL character"),
    ("x%00.bin", "holds a NUL character"),
    ("%FF.bin", "is not UTF-8"),
])
def test_a_uri_outside_the_folder_is_refused(place, uri, why):
    folder, secret = place
    uri = uri.format(secret=secret)
    error = _refused(_gltf(folder, uri), f"buffer 0: uri .* {why}")
    assert repr(uri)[1:-1][:20] in str(error) or "\\x00" in str(error)


def test_devices_fifos_sockets_and_folders_inside_the_folder_are_refused(place):
    folder, _ = place
    os.mkfifo(folder / "pipe.bin")
    (folder / "dir.bin").mkdir()
    sock = socket.socket(socket.AF_UNIX)
    sock.bind(str(folder / "sock.bin"))
    try:
        for name, kind in (("pipe.bin", "a FIFO"), ("dir.bin", "a directory"),
                           ("sock.bin", "a socket")):
            _refused(_gltf(folder, name), f"uri '{name}' names {kind}, not a regular file")
    finally:
        sock.close()


def test_symlinks_that_leave_the_folder_are_refused(place):
    folder, secret = place
    (folder / "link.bin").symlink_to(secret)
    (folder / "zero.bin").symlink_to("/dev/zero")
    (folder / "up").symlink_to(folder.parent)
    _refused(_gltf(folder, "link.bin"), "'link.bin' leads .* outside the file's folder")
    _refused(_gltf(folder, "zero.bin"), "'zero.bin' leads .* outside the file's folder")
    _refused(_gltf(folder, "up/secret.bin"), "leads .* outside the file's folder")


def test_a_symlink_inside_the_folder_is_followed(place):
    folder, _ = place
    (folder / "data.bin").write_bytes(_blob(_good()))
    (folder / "link.bin").symlink_to("data.bin")
    assert bones.load(_gltf(folder, "link.bin")).skins[0].n_vertices == 4


def test_allow_paths_widens_the_sandbox(place):
    folder, secret = place
    for uri in ("../secret.bin", str(secret)):
        path = _gltf(folder, uri)
        _refused(path, "buffer 0: uri")
        skin = bones.load(path, allow_paths=[folder.parent]).skins[0]
        np.testing.assert_array_equal(skin.positions[1], [1, 0, 0])
    (folder / "link.bin").symlink_to(secret)
    assert bones.load(_gltf(folder, "link.bin"), allow_paths=[str(folder.parent)]).skins
    _refused(_gltf(folder, "/dev/zero"), "buffer 0: uri", allow_paths=[folder.parent])


# ------------------------------------------------------------------------ capped reads
def test_reads_stop_at_byte_length(place):
    folder, _ = place
    blob = _blob(_good())
    (folder / "long.bin").write_bytes(blob + MARKER * 1000)
    a = bones.load(_gltf(folder, "long.bin"))
    assert a.skins[0].n_vertices == 4
    (folder / "short.bin").write_bytes(blob[:-8])
    _refused(_gltf(folder, "short.bin"), rf"'short.bin' has {len(blob) - 8} bytes, "
             rf"{len(blob)} are declared")


def test_endless_buffers_are_refused_under_a_memory_cap(place):
    folder, _ = place
    os.mkfifo(folder / "pipe.bin")
    for uri in ("/dev/zero", "pipe.bin"):
        out = load_capped(_gltf(folder, uri, name=f"endless-{len(uri)}.gltf"), seconds=20)
        assert out.outcome == "FormatError", out.output
        assert repr(uri) in out.message


def test_a_big_sparse_file_declared_small_reads_only_what_is_declared(place):
    folder, _ = place
    big = folder / "big.bin"
    with open(big, "wb") as f:
        f.write(_blob(_good()))
        f.truncate(8 << 30)   # 8 GiB, nearly all of it a hole
    out = load_capped(_gltf(folder, "big.bin"), seconds=20)
    assert out.outcome == "ok", out.output
    huge = _gltf(folder, "big.bin", name="huge.gltf", byteLength=8 << 30)
    out = load_capped(huge, seconds=20)
    assert out.outcome == "FormatError", out.output


# ------------------------------------------------------------------------ budgets
def _with_unbacked_positions(count: int, uses: int = 1) -> dict:
    doc = _good()
    doc["accessors"].append({"componentType": 5126, "count": count, "type": "VEC3"})
    k = len(doc["accessors"]) - 1
    doc["meshes"] = [{"primitives": [{"attributes": {"POSITION": k}}] * uses}]
    doc["nodes"][2] = {"name": "body", "mesh": 0}
    doc["nodes"][0]["children"] = [1, 2]
    doc["scenes"] = [{"nodes": [0]}]
    return doc


def test_a_huge_accessor_without_buffer_view_is_refused_under_a_memory_cap(tmp_path):
    for count in (10**9, 10**15, 10**300):
        path = tmp_path / "huge.gltf"
        path.write_text(json.dumps(_with_unbacked_positions(count)))
        out = load_capped(path, seconds=20)
        assert out.outcome == "FormatError", out.output
        assert "budget" in out.message


def test_an_unbacked_accessor_is_made_once_however_often_it_is_used(tmp_path):
    count = 3 * 1000
    path = tmp_path / "shared.gltf"
    path.write_text(json.dumps(_with_unbacked_positions(count, uses=50)))
    one = count * 3 * 8
    a = bones.load(path, max_unbacked_bytes=one)
    assert len(a.skins) == 50 and all(np.all(s.positions == 0) for s in a.skins)
    with pytest.raises(bones.FormatError, match="budget"):
        bones.load(path, max_unbacked_bytes=one - 1)


def test_deep_json_is_a_format_error_under_a_memory_cap(tmp_path):
    for depth in (250, 100_000, 2_000_000):
        path = tmp_path / "deep.gltf"
        text = json.dumps(_good())
        path.write_text(text[:-1] + ', "extras": ' + "[" * depth + "]" * depth + "}")
        out = load_capped(path, seconds=30)
        assert out.outcome == "FormatError", out.output
        assert "nested deeper" in out.message


# ------------------------------------------------------------------------ images
def _chunk(kind: bytes, data: bytes) -> bytes:
    return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))


def _bomb_png(width: int, height: int) -> bytes:
    """A PNG whose header declares width × height RGBA pixels: the pixel data is a few
    bytes of zlib stream that would inflate to all of them."""
    row = b"\0" + b"\0" * 4 * width
    stream = zlib.compressobj(9)
    body = b"".join(stream.compress(row) for _ in range(min(height, 64))) + stream.flush()
    return (b"\x89PNG\r\n\x1a\n" + _chunk(b"IHDR", struct.pack(">IIBBBBB", width, height, 8,
                                                                6, 0, 0, 0))
            + _chunk(b"IDAT", body) + _chunk(b"IEND", b""))


def _textured(folder: Path, image: dict, name: str = "img.gltf", materials: int = 1) -> Path:
    doc = _good()
    doc["images"] = [image]
    doc["textures"] = [{"source": 0}]
    doc["materials"] = [{"pbrMetallicRoughness": {"baseColorTexture": {"index": 0}}}
                        for _ in range(materials)]
    prim = doc["meshes"][0]["primitives"][0]
    doc["meshes"][0]["primitives"] = [{**prim, "material": m} for m in range(materials)]
    path = folder / name
    path.write_text(json.dumps(doc))
    return path


def _data_uri(mime: str, data: bytes) -> str:
    return f"data:{mime};base64," + base64.b64encode(data).decode()


def _png(rgba: np.ndarray, fmt: str = "PNG") -> bytes:
    out = io.BytesIO()
    Image.fromarray(rgba, "RGBA" if fmt != "JPEG" else None).convert(
        "RGB" if fmt == "JPEG" else "RGBA").save(out, format=fmt)
    return out.getvalue()


def test_a_decompression_bomb_is_refused_before_decoding(tmp_path):
    for width, height in ((100_000, 100_000), (9_000, 9_000)):   # 10 Gpx; 81 Mpx > 64 Mpx
        path = _textured(tmp_path, {"uri": _data_uri("image/png", _bomb_png(width, height))})
        out = load_capped(path, seconds=20)
        assert out.outcome == "FormatError", out.output
        assert "image 0: cannot decode" in out.message and "pixels" in out.message


def test_the_pixel_budget_is_an_option(tmp_path):
    rgba = np.random.default_rng(1).integers(0, 256, (20, 30, 4), dtype=np.uint8)
    path = _textured(tmp_path, {"uri": _data_uri("image/png", _png(rgba))})
    np.testing.assert_array_equal(bones.load(path).skins[0].texture, rgba)
    assert bones.load(path, max_image_pixels=600).skins[0].texture.shape == (20, 30, 4)
    with pytest.raises(bones.FormatError, match=r"30 × 20 = 600 pixels exceed the budget of "
                       r"599 \(max_image_pixels\)"):
        bones.load(path, max_image_pixels=599)


_EPS = (b"%!PS-Adobe-3.0 EPSF-3.0\n%%BoundingBox: 0 0 10 10\n"
        b"(" + MARKER + b") print\nnewpath 0 0 moveto 10 10 lineto stroke\nshowpage\n")


@pytest.mark.parametrize(("mime", "data", "match"), [
    ("image/png", _EPS, "not a PNG, JPEG"),
    ("application/postscript", _EPS, "not a PNG, JPEG"),
    ("image/png", b"8BPS\0\1" + b"\0" * 40, "not a PNG, JPEG"),
    ("image/png", b"%PDF-1.4\n" + b"\0" * 40, "not a PNG, JPEG"),
    ("image/png", b"GIF89a" + b"\0" * 40, "not a PNG, JPEG"),
    ("image/png", b"BM" + b"\0" * 60, "not a PNG, JPEG"),
    ("image/jpeg", None, "its bytes are PNG but its mimeType says 'image/jpeg'"),
])
def test_only_allow_listed_formats_are_decoded(tmp_path, monkeypatch, mime, data, match):
    """No external program runs: any attempt to start one fails the test."""
    def no_programs(*args, **kwargs):
        raise AssertionError(f"a program was started: {args}")
    monkeypatch.setattr(subprocess, "Popen", no_programs)
    monkeypatch.setattr(subprocess, "check_call", no_programs)
    if data is None:
        data = _png(np.zeros((2, 2, 4), np.uint8))
    (tmp_path / "image.bin").write_bytes(data)
    for image in ({"uri": _data_uri(mime, data)}, {"uri": "image.bin", "mimeType": mime}):
        error = _refused(_textured(tmp_path, image), f"image 0: cannot decode .*{match}")
        assert MARKER.decode() not in str(error)


def test_jpeg_and_webp_decode_by_their_bytes(tmp_path):
    rgba = np.zeros((8, 8, 4), np.uint8)
    rgba[..., 0], rgba[..., 3] = 200, 255
    for fmt, mime in (("JPEG", "image/jpeg"), ("WEBP", "image/webp")):
        from PIL import features
        if fmt == "WEBP" and not features.check_module("webp"):
            continue
        path = _textured(tmp_path, {"uri": _data_uri(mime, _png(rgba, fmt))})
        texture = bones.load(path).skins[0].texture
        assert texture.shape == (8, 8, 4)
        assert abs(int(texture[..., 0].mean()) - 200) <= 3 and np.all(texture[..., 3] == 255)


def test_each_image_is_decoded_once(tmp_path, monkeypatch):
    calls = []
    real = gltf_materials.decode

    def counted(*args, **kwargs):
        calls.append(args[2])
        return real(*args, **kwargs)
    monkeypatch.setattr(gltf_materials, "decode", counted)
    rgba = np.full((4, 4, 4), 77, np.uint8)
    path = _textured(tmp_path, {"uri": _data_uri("image/png", _png(rgba))}, materials=3)
    a = bones.load(path)
    assert len(a.skins) == 3 and calls == ["image 0"]
    for skin in a.skins:
        np.testing.assert_array_equal(skin.texture, rgba)


def test_an_image_uri_is_sandboxed_too(place):
    folder, _ = place
    path = _textured(folder, {"uri": "../secret.bin", "mimeType": "image/png"})
    _refused(path, "image 0: uri '../secret.bin' climbs out of the file's folder")


# ------------------------------------------------------------------------ values
@pytest.mark.parametrize(("change", "match"), [
    (lambda d: d["meshes"][0]["primitives"][0]["attributes"].update(JOINTS_01=1),
     "attribute 'JOINTS_01' is not JOINTS_n"),
    (lambda d: d["nodes"][1].update(translation=[0, 1e20, 1e400]),
     "node 1 translation is not finite"),
    (lambda d: d["accessors"][0].update(count=1e20), "count must be an integer"),
    (lambda d: d["nodes"][1].update(translation=[0, 10**400, 0]),
     "node 1 translation is not finite"),
    (lambda d: d["buffers"][0].update(byteLength=[0, 1e20]), "byteLength must be an integer"),
])
def test_odd_values_are_format_errors(tmp_path, change, match):
    doc = _good()
    change(doc)
    path = tmp_path / "odd.gltf"
    path.write_text(json.dumps(doc))
    _refused(path, match)


def test_a_5000_digit_integer_is_a_format_error(tmp_path):
    path = tmp_path / "digits.gltf"
    path.write_text(json.dumps(_good()).replace('"count": 4', '"count": ' + "9" * 5000, 1))
    _refused(path, "5000 digits")


def test_a_byte_order_mark_before_the_json_loads(tmp_path):
    path = tmp_path / "bom.gltf"
    path.write_bytes(b"\xef\xbb\xbf" + json.dumps(_good()).encode())
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        a = bones.load(path)
    assert a.skeleton.names == ("root", "arm")


# ------------------------------------------------------------------------ the sandbox itself
def test_a_gltf_named_through_a_symlink_loads_with_uris_beside_the_link(place):
    folder, _ = place
    (folder / "data.bin").write_bytes(_blob(_good()))
    real = _gltf(folder, "data.bin")
    link = folder / "link.gltf"
    link.symlink_to(real.name)
    assert bones.load(link).skins[0].n_vertices == 4


def test_resolve_reference_and_read_regular_for_any_reader(tmp_path):
    from bones.io.files import read_regular, resolve_reference

    (tmp_path / "a b").mkdir()
    (tmp_path / "a b" / "page.png").write_bytes(b"0123456789")
    target = resolve_reference("a%20b/page.png", tmp_path, source=tmp_path / "atlas.txt")
    assert target == (tmp_path / "a b" / "page.png").resolve()
    assert read_regular(target) == b"0123456789"
    assert read_regular(target, 4) == b"0123"
    with pytest.raises(bones.FormatError, match="has 10 bytes, 11 are declared") as e:
        read_regular(target, 11, name="a%20b/page.png", source=tmp_path / "atlas.txt")
    assert e.value.path == str(tmp_path / "atlas.txt")
    with pytest.raises(bones.FormatError, match="climbs out"):
        resolve_reference("../x", tmp_path / "a b")
    assert resolve_reference("../a b/page.png", tmp_path / "a b") == target
    assert resolve_reference("../page.png", tmp_path / "a b" / "c",
                             allowed=[tmp_path / "a b"]) == target
    with pytest.raises(bones.FormatError, match="a directory"):
        resolve_reference("a b", tmp_path)
    with pytest.raises(bones.FormatError, match="uri must be a string"):
        resolve_reference(7, tmp_path)
    with pytest.raises(bones.FormatError, match="is empty"):
        resolve_reference("", tmp_path)
