"""Every registered reader, fuzzed through `bones.load`: random bytes, and mutations of real
files and of files bones writes itself, may only raise FormatError (or warn FormatWarning).

A reader's failure here is a crash a stranger's file could cause. Crashes found in a reader
that is still to be fixed are kept as reproducers (``REPRODUCERS``), each an expected,
non-strict failure naming the exception, so they pass once the reader is fixed.
"""

from __future__ import annotations

import warnings
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import bones
from bones.io.registry import FORMATS

from conftest import DATA

#: Real files of each format (by reader name), relative to the shared data folder.
REAL = {"tutorial": ["gpwiki/humanSkel.txt", "gpwiki/human18Skel.txt", "gpwiki/starSkel.txt"],
        "bvh": ["bvh/test_freebvh.bvh", "bvh/test_mocapbank.bvh"],
        "gltf": ["gltf/RiggedSimple.glb", "gltf/SimpleSkin.gltf", "gltf/InterpolationTest.glb"],
        "native": [],
        "dragonbones": ["dragonbones/bullet_01_ske.json", "dragonbones/mecha_1406_ske.dbbin"]}
#: What each format's files are written from (bones' own output is fuzzed too).
WRITTEN_FROM = {"tutorial": "gpwiki/humanSkel.txt", "bvh": "bvh/test_freebvh.bvh",
                "gltf": "gltf/RiggedSimple.glb", "native": "gltf/RiggedSimple.glb",
                "dragonbones": "dragonbones/Dragon_ske.json"}
SUFFIX = {f.name: f.suffixes[0] for f in FORMATS}
GLTF_JSON = ".gltf"

def _sources() -> dict[str, list[bytes]]:
    """The seed files for every format: the real ones that are present, and those bones writes
    from a real file, read as bytes."""
    import tempfile

    out: dict[str, list[bytes]] = {name: [] for name in SUFFIX}
    for name, files in REAL.items():
        out[name] += [(DATA / f).read_bytes() for f in files if (DATA / f).exists()]
    with tempfile.TemporaryDirectory() as tmp, warnings.catch_warnings():
        warnings.simplefilter("ignore", bones.FormatWarning)
        for name, src in WRITTEN_FROM.items():
            if not (DATA / src).exists():
                continue
            suffixes = [SUFFIX[name]] + ([GLTF_JSON] if name == "gltf" else [])
            for suffix in suffixes:
                target = Path(tmp) / f"written{suffix}"
                bones.save(bones.load(DATA / src), target)
                out[name].append(target.read_bytes())
    return out


SOURCES = _sources()


def only_format_errors(data: bytes, suffix: str, folder: Path) -> None:
    """Write `data` as a file with `suffix` and load it: a FormatError is fine, and so is
    success; anything else propagates (and fails the test)."""
    path = folder / f"fuzzed{suffix}"
    path.write_bytes(data)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", bones.FormatWarning)
        try:
            bones.load(path)
        except bones.FormatError as e:
            assert e.path == str(path), f"the error names {e.path!r}, not the file read"


@st.composite
def mutations(draw, seeds: list[bytes]) -> bytes:
    """A seed file with a few byte-level edits: flips, inserted or deleted runs, a truncation,
    a duplicated chunk, or a number replaced by an extreme one."""
    data = bytearray(draw(st.sampled_from(seeds)))
    for _ in range(draw(st.integers(1, 5))):
        op = draw(st.sampled_from(["flip", "insert", "delete", "truncate", "duplicate",
                                   "number", "token"]))
        pos = draw(st.integers(0, max(0, len(data) - 1)))
        if op == "token":
            data = bytearray(_replace_token(bytes(data), draw))
        elif op == "flip" and data:
            data[pos] ^= 1 << draw(st.integers(0, 7))
        elif op == "insert":
            data[pos:pos] = draw(st.binary(min_size=1, max_size=8))
        elif op == "delete":
            del data[pos:pos + draw(st.integers(1, 64))]
        elif op == "truncate":
            del data[pos:]
        elif op == "duplicate":
            data[pos:pos] = data[pos:pos + draw(st.integers(1, 256))]
        else:
            data[pos:pos] = draw(st.sampled_from(EXTREME_TOKENS))
    return bytes(data)


EXTREME_TOKENS = [b"1e999", b"-1e308", b"nan", b"9" * 400, b"0" * 30 + b"7", b"-0", b"1e-320",
                  b"4294967296", b"-1", b"[[[[[[", b"}}}", b'"', b"\xef\xbb\xbf", b"\x00",
                  "\u00b2".encode(), "\u0663".encode(), b"\t\r\n", b"", b"0", b"x"]


def _replace_token(data: bytes, draw) -> bytes:
    """`data` with one white-space separated token replaced by an extreme one; half the time
    the token is taken from a short line (headers, hierarchy and bone lines rather than
    long rows of motion data)."""
    lines = data.split(b"\n")
    short = [i for i, ln in enumerate(lines) if 0 < len(ln.split()) < 8]
    pick = short if short and draw(st.booleans()) else range(len(lines))
    i = draw(st.sampled_from(list(pick)))
    tokens = lines[i].split()
    if not tokens:
        return data
    k = draw(st.integers(0, len(tokens) - 1))
    tokens[k] = draw(st.sampled_from(EXTREME_TOKENS))
    lines[i] = b" ".join(tokens)
    return b"\n".join(lines)


HOSTILE_VALUES = [None, True, -1, 0, 2 ** 31, 2 ** 64, -(2 ** 63) - 1, 10 ** 400, 1e308,
                  -1e308, 1e-320, 0.5, "", "x", "../x.bin", "data:,", [], [0], [[0]],
                  [1e308] * 16, {}, {"a": 1}, [0, 1e20], [-1, 0], [300], "a\x00b.bin",
                  "\u00b2", "/dev/zero", "%2E%2E%2Fx.bin"]


def _json_paths(value, path=()):
    """Every (path, value) of a JSON document, depth first."""
    yield path, value
    if isinstance(value, dict):
        for k, v in value.items():
            yield from _json_paths(v, (*path, k))
    elif isinstance(value, list):
        for i, v in enumerate(value[:50]):
            yield from _json_paths(v, (*path, i))


@st.composite
def json_mutations(draw, seeds: list[bytes]) -> bytes:
    """A JSON seed with a few values (anywhere in the tree) replaced by hostile ones or
    removed: wrong types, extreme numbers, empty containers."""
    import copy
    import json

    doc = copy.deepcopy(json.loads(draw(st.sampled_from(seeds))))
    for _ in range(draw(st.integers(1, 3))):
        paths = [p for p, _ in _json_paths(doc) if p]
        if not paths:
            break
        where = draw(st.sampled_from(paths))
        parent = doc
        for key in where[:-1]:
            parent = parent[key]
        if isinstance(parent, dict) and draw(st.booleans()) and draw(st.booleans()):
            del parent[where[-1]]
        else:
            parent[where[-1]] = copy.deepcopy(draw(st.sampled_from(HOSTILE_VALUES)))
    return json.dumps(doc).encode()


def _json_seeds(name: str) -> list[bytes]:
    return [s for s in SOURCES[name] if s.lstrip()[:1] == b"{"]


FORMAT_CASES = [pytest.param(name, id=name) for name in SUFFIX]
_FUZZ = settings(max_examples=150, deadline=None,
                 suppress_health_check=[HealthCheck.too_slow,
                                        HealthCheck.function_scoped_fixture])


@pytest.mark.parametrize("name", FORMAT_CASES)
@_FUZZ
@given(data=st.binary(max_size=600), lead=st.sampled_from(
    [b"", b"# ", b"[FRAME]\n", b"HIERARCHY\nROOT ", b'{"format": "bones", "bones": ',
     b'{"asset": {"version": "2.0"}, ', b"glTF\x02\x00\x00\x00"]))
def test_random_bytes_raise_only_format_errors(name, tmp_path, data, lead):
    only_format_errors(lead + data, SUFFIX[name], tmp_path)


@pytest.mark.parametrize("name", FORMAT_CASES)
@_FUZZ
@given(data=st.data())
def test_mutated_files_raise_only_format_errors(name, tmp_path, data):
    seeds = SOURCES[name]
    if not seeds:
        pytest.skip(f"no {name} files to mutate (the shared data folder {DATA} is missing)")
    only_format_errors(data.draw(mutations(seeds)), SUFFIX[name], tmp_path)


JSON_CASES = [c for c in FORMAT_CASES if c.id in ("native", "gltf")]


@pytest.mark.parametrize("name", JSON_CASES)
@_FUZZ
@given(data=st.data())
def test_json_values_replaced_raise_only_format_errors(name, tmp_path, data):
    seeds = _json_seeds(name)
    if not seeds:
        pytest.skip(f"no {name} JSON files to mutate (the shared data folder {DATA} is "
                    "missing)")
    only_format_errors(data.draw(json_mutations(seeds)), SUFFIX[name] if name == "native"
                       else GLTF_JSON, tmp_path)


def test_every_registered_reader_is_fuzzed():
    readers = {f.name for f in FORMATS if f.read is not None}
    assert readers <= set(SUFFIX) and readers <= set(WRITTEN_FROM)


def _bvh_with(old: bytes, new: bytes) -> bytes:
    return (DATA / "bvh" / "test_freebvh.bvh").read_bytes().replace(old, new, 1)


def _gltf_with(edit) -> bytes:
    import json

    doc = json.loads((DATA / "gltf" / "SimpleSkin.gltf").read_bytes())
    edit(doc)
    return json.dumps(doc).encode()


#: Inputs that once made a reader raise something other than FormatError: (suffix, the
#: file's bytes).
REPRODUCERS = [
    pytest.param(".bvh", lambda: _bvh_with(b"Frames: 69", "Frames: \u00b2".encode()),
                 id="bvh-frames-superscript-two"),
    pytest.param(".gltf", lambda: _gltf_with(lambda d: d["buffers"][0].update(
                 uri="a\x00b.bin")), id="gltf-nul-in-uri"),
]


@pytest.mark.parametrize(("suffix", "build"), REPRODUCERS)
def test_reproducers_raise_only_format_errors(suffix, build, tmp_path):
    if not (DATA / "bvh").exists() or not (DATA / "gltf").exists():
        pytest.skip(f"the shared data folder {DATA} is missing")
    only_format_errors(build(), suffix, tmp_path)
