"""``bones.show`` and ``to_html`` without a browser: what the widget carries and the static
HTML holds (the browser side is in test_view_browser.py)."""

from __future__ import annotations

import base64
import re

import pytest
from hypothesis import given
from hypothesis import strategies as st

import bones
from bones import samples
from bones.view.modules import js_string
from bones.view.server import ROUTES, ViewServer


def test_show_carries_the_export_and_starts_on_the_first_clip(tmp_path):
    widget = bones.show(samples.animated_human())
    assert widget.clip == "walk" and widget.time == 0.0 and widget.playing
    path = tmp_path / "shown.glb"
    path.write_bytes(widget.glb)
    again = bones.load(path)
    assert again.skeleton.names == samples.human_skeleton().names
    assert list(again.clips) == ["walk"]
    assert widget.meta["dim"] == 2 and widget.meta["names"] == list(again.skeleton.names)
    assert "createViewer" in widget._esm and "export default" in widget._esm


def test_show_starts_on_a_clip_of_morph_weights_only():
    from test_morph_roundtrip import morphed_asset

    widget = bones.show(morphed_asset(), clip="cubic")
    assert widget.clip == "cubic"
    assert [c for c, _ in widget.meta["clips"]] == ["talk", "cubic"]


def test_show_refuses_a_clip_the_file_lacks():
    with pytest.raises(KeyError, match=r"no clip 'run'.*walk"):
        bones.show(samples.animated_human(), clip="run")


def test_output_has_the_widget_view_and_a_static_html_copy():
    widget = bones.show(samples.animated_human())
    data, _ = widget._repr_mimebundle_()
    assert "application/vnd.jupyter.widget-view+json" in data
    assert data["text/html"].startswith("<div id=\"bones-view-")
    lean = bones.show(samples.animated_human(), embed_static=False)
    assert "text/html" not in lean._repr_mimebundle_()[0]


def test_static_html_inlines_everything_and_closes_its_script_once():
    html = bones.view.to_html(samples.animated_human(), "walk")
    assert html.count("</script") == 1 and html.count("<script") == 1
    assert not re.search(r"""(src|href)=["']?https?:""", html)
    glb = re.search(r'fromBase64\("([A-Za-z0-9+/=]+)"\)', html).group(1)
    assert base64.b64decode(glb)[:4] == b"glTF"


@given(st.text())
def test_js_strings_are_safe_inside_a_script_element(text):
    literal = js_string(text)
    assert "</" not in literal and "<!--" not in literal
    assert literal.startswith('"') and literal.endswith('"')


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    path = tmp_path_factory.mktemp("view") / "figure.json"
    bones.save(samples.animated_human(), path)
    s = ViewServer(path, 0)
    yield s
    s.server_close()


@given(st.text(alphabet=st.characters(codec="ascii", exclude_characters="\r\n"), max_size=60))
def test_no_other_request_path_is_served(server, path):
    """Whatever the request path, only the fixed routes answer (query strings aside)."""
    status, body, _ = server.respond(path)
    route = path.split("?", 1)[0].split("#", 1)[0]
    if route in ROUTES or route in ("/state", "/model.glb", "/favicon.ico"):
        assert status < 400
    else:
        assert status == 404 and body == b"not found\n"
