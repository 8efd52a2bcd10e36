// The page `bones view` serves: plays /model.glb and reloads it when /state says the file
// changed on disk (polled twice a second). ?instances=N shows N copies (frame-rate checks).
// window.bonesView is the viewer (see viewer.js), for the console and for tests.
import * as THREE from "/static/three.js";
import {createViewer} from "/static/viewer.js";

const params = new URLSearchParams(location.search);
const viewer = createViewer(THREE, document.getElementById("view"),
                            {instances: Number(params.get("instances")) || 1});
window.bonesView = viewer;
viewer.version = null;
viewer.error = null;

// The export of the version /state names: 409 means the file changed (or stopped loading)
// between the two requests, so /state is read again (a few times, then the next poll).
async function fetchState() {
  for (let tries = 0; tries < 3; tries++) {
    const state = await (await fetch("/state", {cache: "no-store"})).json();
    if (state.version === viewer.version || state.error) return {state, glb: null};
    const response = await fetch(`/model.glb?v=${state.version}`, {cache: "no-store"});
    if (response.status === 409) continue;
    if (!response.ok) throw new Error(`/model.glb: HTTP ${response.status}`);
    return {state, glb: await response.arrayBuffer()};
  }
  return {state: null, glb: null};
}

async function refresh() {
  const {state, glb} = await fetchState();
  if (state === null || state.version === viewer.version) return;
  document.title = `bones view: ${state.source}`;
  if (state.error) {
    viewer.error = state.error;
    viewer.showError(state.error);
    viewer.version = state.version;
    return;
  }
  const before = viewer.state();
  await viewer.load(glb, state.meta, {keepCamera: viewer.version !== null});
  if (before.clip && viewer.clipNames().includes(before.clip)) {
    viewer.setClip(before.clip, 0);
    viewer.setTime(before.time);
  }
  viewer.error = null;
  viewer.version = state.version;
}

async function poll() {
  try {
    await refresh();
  } catch (e) {
    viewer.showError(String(e && e.message || e));
  }
  setTimeout(poll, 500);
}
poll();
