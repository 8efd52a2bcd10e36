"""The viewer in a real engine: three.js in headless Chromium plays bones' glTF exports.

three.js's GLTFLoader and AnimationMixer are an evaluator of our glTF written by others: the
bone world matrices they give through the page (``window.bonesView.sample``) must match
``bones.fk`` of the file within 1e-5 of the figure's size, for CMU 01_01 (BVH), Fox (a skinned
glTF with three clips) and the built-in 2D human. The meshes three.js draws under bones'
own camera must cover the pixels ``bones.render`` covers (a loose tolerance: the two
rasterisers differ along edges). Every export the tests play passes the Khronos
glTF-Validator. The widget's state goes from Python through the page and back, and the
static HTML plays without a server. One Chromium serves the whole module.
"""

from __future__ import annotations

import base64
import json
import os
import time

import numpy as np
import pytest

import bones
from bones import samples
from bones.view.payload import payload_of
from browser_support import (
    browser,
    new_page,
    open_viewer,
    sampled_world,
    serving,
    silhouette,
)

from conftest import data_file

#: Where a silhouette may differ from bones' render: this share of the pixels either covers
#: (edges rasterise differently: antialiasing in three.js, none in bones).
SILHOUETTE_TOLERANCE = 0.02
SIZE = (160, 160)


@pytest.fixture(scope="module")
def chromium():
    with browser() as b:
        yield b


@pytest.fixture
def page(chromium):
    p = new_page(chromium)
    yield p
    p.close()


def _as_4x4(world: np.ndarray) -> np.ndarray:
    """3×3 2D world matrices (..., 3, 3) as the 4×4 of the z = 0 plane glTF gets."""
    if world.shape[-1] == 4:
        return world
    out = np.broadcast_to(np.eye(4), (*world.shape[:-2], 4, 4)).copy()
    out[..., :2, :2] = world[..., :2, :2]
    out[..., :2, 3] = world[..., :2, 2]
    return out


def _figure_size(asset) -> float:
    """The largest extent of the bone heads over the rest pose and the first clip."""
    s = asset.skeleton
    clip = next(iter(asset.clips.values()))
    world = bones.fk(s, clip.sample(np.linspace(0, clip.duration, 50)))
    heads = world[..., :s.dim, s.dim].reshape(-1, s.dim)
    return float(np.max(heads.max(axis=0) - heads.min(axis=0)))


def _assert_world_close(got: np.ndarray, want: np.ndarray, size: float) -> None:
    """Bone origins within 1e-5 of the figure's size; axes (unit-free) within 1e-5."""
    np.testing.assert_allclose(got[..., :3, 3], want[..., :3, 3], rtol=0, atol=1e-5 * size)
    np.testing.assert_allclose(got[..., :3, :3], want[..., :3, :3], rtol=0, atol=1e-5)


def _check_against_fk(page, asset, key_times: dict[str, np.ndarray]) -> None:
    """three.js's world matrices at each clip's times equal bones.fk of the asset."""
    size = _figure_size(asset)
    s = asset.skeleton
    for clip, times in key_times.items():
        got = sampled_world(page, clip, [float(t) for t in times], s.n_bones)
        want = _as_4x4(bones.fk(s, asset.clips[clip].sample(np.asarray(times))))
        _assert_world_close(got, want, size)


def _human_file(tmp_path):
    path = tmp_path / "human.json"
    bones.save(samples.animated_human(), path)
    return path


def test_every_export_played_here_passes_the_validator(tmp_path):
    """The pages above play payload_of(file).glb (the same bytes for the same file)."""
    from test_gltf_validator import _validate
    from test_morph_roundtrip import morphed_asset

    written = []
    for name, source in (("fox", data_file("gltf", "Fox.glb")),
                         ("cmu", data_file("bvh", "01_01.bvh")),
                         ("human", _human_file(tmp_path)), ("morphs", morphed_asset())):
        path = tmp_path / f"{name}.glb"
        path.write_bytes(payload_of(source).glb)
        written.append(path)
    report = _validate(written)
    errors = {p: [m for m in r["messages"] if m["severity"] == 0]
              for p, r in report.items() if r["errors"]}
    assert set(report) == {str(p) for p in written} and errors == {}


def test_fox_three_clips_match_fk(page):
    path = data_file("gltf", "Fox.glb")
    asset = bones.load(path)
    assert len(asset.clips) == 3
    rng = np.random.default_rng(1)
    times = {name: np.sort(rng.uniform(0, c.duration * 0.999, 5))
             for name, c in asset.clips.items()}
    with serving(path) as server:
        open_viewer(page, server.url)
        assert page.evaluate("window.bonesView.clipNames()") == list(asset.clips)
        _check_against_fk(page, asset, times)
    assert page.errors == []


def test_cmu_bvh_matches_fk_on_and_between_frames(page):
    path = data_file("bvh", "01_01.bvh")
    asset = bones.load(path)
    clip = next(iter(asset.clips.values()))
    dt = clip.duration / 100
    # on frames and between them (the export keeps the keys; both sides interpolate)
    times = {clip.name: np.array([0.0, 1.0, 5.0, 12.5, 20.0, 1.0 + dt / 3, 7.0 + dt / 2])}
    with serving(path) as server:
        open_viewer(page, server.url)
        _check_against_fk(page, asset, times)
    assert page.errors == []


def test_2d_tutorial_human_matches_fk_and_is_orthographic(page, tmp_path):
    path = _human_file(tmp_path)
    asset = bones.load(path)
    # the export samples 2D clips at 30 frames per second: compare on those frames
    frames = np.arange(0, 30) / 30.0
    with serving(path) as server:
        open_viewer(page, server.url)
        assert page.evaluate("window.bonesView.camera") == "OrthographicCamera"
        _check_against_fk(page, asset, {"walk": frames[::3]})
        payload = server.watched.current()[1]
        # between frames three.js interpolates the export as bones does when it reads it back
        again = tmp_path / "again.glb"
        again.write_bytes(payload.glb)
        reread = bones.load(again)
        between = [0.05, 0.51, 0.87]
        got = sampled_world(page, "walk", between, asset.skeleton.n_bones)
        want = bones.fk(reread.skeleton, reread.clips["walk"].sample(np.array(between)))
        _assert_world_close(got, want, _figure_size(asset))
    assert page.errors == []


def _bones_silhouette(asset, clip: str, t: float, camera) -> np.ndarray:
    from bones.render import NoContextError, Renderer

    try:
        r = Renderer.headless(SIZE)
    except NoContextError as e:
        pytest.skip(f"no OpenGL context for bones' own render: {e}")
    try:
        r.begin(camera)
        world = bones.fk(asset.skeleton, asset.clips[clip].sample(t))
        for skin in asset.skins:
            plain = skin.replace(texture=None, uv=None, colors=None)
            r.draw_skin(plain, world, lit=False)
        return r.read()
    finally:
        r.release()


def _compare_silhouettes(page, asset, clip: str, t: float, camera) -> None:
    mine = _bones_silhouette(asset, clip, t, camera)[..., :3].max(axis=-1) > 64
    theirs = silhouette(page, clip, t, camera.matrix(SIZE[0] / SIZE[1]), SIZE)
    theirs = theirs[..., :3].max(axis=-1) > 64
    covered = mine | theirs
    assert mine.sum() > 0.05 * mine.size                 # the figure is really in view
    differ = (mine ^ theirs).sum() / covered.sum()
    assert differ < SILHOUETTE_TOLERANCE, differ


def test_fox_silhouette_matches_bones_render(page):
    from bones.render import OrbitCamera

    path = data_file("gltf", "Fox.glb")
    asset = bones.load(path)
    world = bones.fk(asset.skeleton, asset.clips["Walk"].sample(0.3))
    camera = OrbitCamera.framing(asset.skins[0].deform(world), yaw=0.9, pitch=0.2)
    with serving(path) as server:
        open_viewer(page, server.url)
        _compare_silhouettes(page, asset, "Walk", 0.3, camera)


def test_2d_silhouette_matches_bones_render(page, tmp_path):
    from bones.render import Camera2D

    path = _human_file(tmp_path)
    asset = bones.load(path)
    world = bones.fk(asset.skeleton, asset.clips["walk"].sample(0.4))
    camera = Camera2D.framing(asset.skins[0].deform(world))
    with serving(path) as server:
        open_viewer(page, server.url)
        _compare_silhouettes(page, asset, "walk", 0.4, camera)


def test_controls_crossfade_onion_and_hover(page):
    path = data_file("gltf", "Fox.glb")
    with serving(path) as server:
        open_viewer(page, server.url)
        page.evaluate("window.bonesView.setClip('Run', 0.5)")
        assert page.evaluate("window.bonesView.state().clip") == "Run"
        assert page.evaluate("window.bonesView.fading()") is True
        page.select_option("select[title=speed]", "0.5")
        assert page.evaluate("window.bonesView.state().speed") == 0.5
        page.check("text=onion skin")
        page.wait_for_timeout(200)
        assert page.evaluate("window.bonesView.ghostsShown()") == 6
        page.click("button[title^=play]")
        assert page.evaluate("window.bonesView.state().playing") is False
        # hovering a joint (the figure held still) names its bone; a click selects it
        x, y, name = page.evaluate("window.bonesView.jointOnScreen(5)")
        page.mouse.move(x, y)
        assert page.inner_text(".bv-label") == name
        page.mouse.click(x, y)
        assert page.evaluate("window.bonesView.state().selectedBone") == name
    assert page.errors == []


def test_page_reloads_when_the_file_changes(page, tmp_path):
    path = tmp_path / "figure.json"
    bones.save(samples.animated_human(), path)
    with serving(path) as server:
        open_viewer(page, server.url)
        first = page.evaluate("window.bonesView.version")
        framed = page.evaluate("window.bonesView.cameraPosition")
        page.mouse.move(300, 200)                  # pan the view: a reload keeps it
        page.mouse.down(button="right")
        page.mouse.move(360, 240, steps=5)
        page.mouse.up(button="right")
        moved = page.evaluate("window.bonesView.cameraPosition")
        assert moved != pytest.approx(framed)
        s = samples.human_skeleton()
        bones.save(bones.Asset(s, {}, []), path)
        os.utime(path, ns=(time.time_ns(), time.time_ns() + 10**9))
        page.wait_for_function(f"window.bonesView.version > {first}", timeout=10_000)
        assert page.evaluate("window.bonesView.clipNames()") == []
        assert page.evaluate("window.bonesView.cameraPosition") == pytest.approx(moved)
        path.write_text("{ not json")
        page.wait_for_function("window.bonesView.error !== null", timeout=10_000)
        shown = page.inner_text(".bv-error")
        assert "FormatError" in shown and "figure.json" in shown
        assert any("FormatError" in e for e in page.errors)          # on the console too


def _model_shim(page, widget) -> None:
    """A minimal anywidget model in the page holding the widget's state; the page's
    ``saved`` list collects what the front end sends back with save_changes()."""
    state = {k: widget.get_state()[k] for k in ("clip", "time", "playing", "speed", "fade",
                                                  "selected_bone", "height", "meta")}
    page.evaluate("""([state, glb]) => {
      const raw = atob(glb), bytes = new Uint8Array(raw.length);
      for (let i = 0; i < raw.length; i++) bytes[i] = raw.charCodeAt(i);
      state.glb = new DataView(bytes.buffer);
      const handlers = {}, dirty = {};
      window.saved = [];
      window.model = {
        get: (k) => state[k],
        set: (k, v) => { state[k] = v; dirty[k] = v; },
        save_changes: () => {
          window.saved.push({...dirty});
          for (const k in dirty) delete dirty[k];
        },
        on: (name, cb) => { (handlers[name] = handlers[name] || []).push(cb); },
        off: () => {},
        fromPython: (k, v) => {
          state[k] = v;
          (handlers[`change:${k}`] || []).forEach((cb) => cb());
        },
      };
    }""", [json.loads(json.dumps(state)), base64.b64encode(widget.glb).decode()])


def test_widget_state_round_trips_through_the_browser(page):
    """The widget's front end (its real ``_esm``) in Chromium, driven through a stand-in
    for the anywidget model written in this test (:func:`_model_shim`: get, set, on,
    save_changes), not through Jupyter's widget manager: Python's trait changes are
    forwarded by hand, and what the page saves is applied back with ``set_state``."""
    path = data_file("gltf", "Fox.glb")
    widget = bones.show(path, clip="Walk")
    page.set_content("<div id=out style='width:480px'></div>")
    _model_shim(page, widget)
    page.evaluate("""async (esm) => {
      const url = URL.createObjectURL(new Blob([esm], {type: "text/javascript"}));
      const mod = await import(url);
      await mod.default.render({model: window.model, el: document.getElementById("out")});
    }""", widget._esm)
    page.wait_for_function("document.getElementById('out').bonesView.framesDrawn > 0")

    def to_page(change):
        page.evaluate("([k, v]) => window.model.fromPython(k, v)",
                      [change["name"], change["new"]])

    widget.observe(to_page, names=["clip", "time", "playing", "selected_bone", "fade"])
    widget.playing = False
    widget.fade = 0.0
    widget.clip = "Run"
    assert page.evaluate("document.getElementById('out').bonesView.fading()") is False
    widget.time = 0.4
    widget.selected_bone = "b_Head_05"
    view = "document.getElementById('out').bonesView.state()"
    shown = page.evaluate(view)
    assert shown["clip"] == "Run" and not shown["playing"]
    assert shown["time"] == pytest.approx(0.4)
    assert shown["selectedBone"] == "b_Head_05"
    # the page answers: its state comes back to Python through save_changes
    widget.unobserve(to_page, names=["clip", "time", "playing", "selected_bone", "fade"])
    page.evaluate("document.getElementById('out').bonesView.setTime(0.9)")
    for changes in page.evaluate("window.saved"):
        widget.set_state(changes)
    assert widget.time == pytest.approx(0.9)
    assert widget.clip == "Run" and widget.selected_bone == "b_Head_05"
    # a click on a joint in the view selects its bone in Python
    x, y, name = page.evaluate("document.getElementById('out').bonesView.jointOnScreen(12)")
    assert name != "b_Head_05"
    page.evaluate("window.saved.length = 0")
    page.mouse.click(x, y)
    for changes in page.evaluate("window.saved"):
        widget.set_state(changes)
    assert widget.selected_bone == name
    assert page.errors == []


def test_static_html_plays_without_a_server(page):
    path = data_file("gltf", "Fox.glb")
    html = bones.show(path, clip="Run").to_html()
    assert "http" not in html.split("<script", 1)[0]
    page.set_content(f"<!doctype html><body>{html}</body>")
    page.wait_for_function("document.querySelector('[id^=bones-view-]').bonesView"
                           " && document.querySelector('[id^=bones-view-]')"
                           ".bonesView.framesDrawn > 0")
    state = page.evaluate("document.querySelector('[id^=bones-view-]').bonesView.state()")
    assert state["clip"] == "Run"
    asset = bones.load(path)
    got = page.evaluate("document.querySelector('[id^=bones-view-]').bonesView"
                        ".sample('Run', [0.25])")
    got = np.asarray(got).reshape(1, -1, 4, 4).transpose(0, 1, 3, 2)
    want = bones.fk(asset.skeleton, asset.clips["Run"].sample(np.array([0.25])))
    _assert_world_close(got, want, _figure_size(asset))
    assert page.errors == []


def test_morph_targets_play_as_bones_deforms_them(page, tmp_path):
    """three.js's morph weights and its CPU-deformed vertices (morphs, then skinning) of a
    skinned, morphing strip equal Clip.sample_morphs and Skin.deform with those weights."""
    from test_morph_roundtrip import morphed_asset

    path = tmp_path / "morphs.glb"
    bones.save(morphed_asset(), path)
    asset = bones.load(path)
    skin = asset.skins[0]
    with serving(path) as server:
        open_viewer(page, server.url)
        assert page.inner_text(".bv-morphs summary") == "2 morph target(s)"
        for clip in ("talk", "cubic"):
            times = [0.0, 0.3, 0.8, 1.2]
            shown = page.evaluate("([c, t]) => window.bonesView.morphed(c, t)", [clip, times])
            for t, (mesh,) in zip(times, shown, strict=True):
                weights = asset.clips[clip].sample_morphs(t)[skin.morphs.mesh or skin.name]
                np.testing.assert_allclose(mesh["weights"], weights, atol=1e-6)
                world = bones.fk(asset.skeleton, asset.clips[clip].sample(t))
                want = skin.deform(world, morph_weights=weights)
                got = np.asarray(mesh["vertices"]).reshape(-1, 3)
                np.testing.assert_allclose(got, want, atol=1e-5 * 2.0)     # the strip is 2 tall
    assert page.errors == []


def test_a_rigid_mesh_on_a_bone_moves_with_it(page, tmp_path):
    """A mesh bones writes on its bone's node (one bone, weight 1) is that node in three.js."""
    from test_gltf_validator import _rigid_triangle

    asset = _rigid_triangle()
    turn = bones.Track("tip", "rotation", [0.0, 1.0], [[1, 0, 0, 0], [np.cos(0.4), 0,
                                                                       np.sin(0.4), 0]])
    asset = bones.Asset(asset.skeleton, {"turn": bones.Clip("turn", asset.skeleton, [turn])},
                        asset.skins)
    path = tmp_path / "rigid.glb"
    bones.save(asset, path)
    with serving(path) as server:
        open_viewer(page, server.url)
        got = sampled_world(page, "turn", [0.25, 0.75], 2)
        want = bones.fk(asset.skeleton, asset.clips["turn"].sample(np.array([0.25, 0.75])))
        _assert_world_close(got, want, 1.0)
    assert page.errors == []
