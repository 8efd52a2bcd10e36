// The bones viewer: plays bones' glTF export of a file with three.js.
//
// createViewer(THREE, container, options) builds the picture and its controls inside
// `container` and returns the viewer object the page, the Jupyter widget and the static HTML
// drive: load(glb, meta), setClip, setTime, play/pause, setSpeed, setFade, selectBone,
// onChange, and the test hooks sample(clip, times) (bone world matrices), morphed(clip,
// times) (morph weights and deformed vertices) and silhouette(...) (a picture under a given
// view-projection). THREE is the module of three.js with GLTFLoader,
// OrbitControls and cloneSkinned (three.js in this folder); nothing here imports it, so the
// widget and the static HTML can pass it in however they load it.
//
// `meta` is what bones knows about the figure and glTF does not: {dim, names, parents,
// lengths, clips: [[name, duration]...], notes, source}. The camera frames the box that the
// meshes at rest and every bone head and tip in every clip (sampled) reach.
// Bones are glTF nodes 0..J-1 in skeleton order (bones' writer puts them first).

const HEAD = [1, 0, 0], TAIL = [0, 1, 0];             // the tutorial's bone colours
const SELECTED_HEAD = [0, 0, 1], SELECTED_TAIL = [1, 1, 0];
const ONION_STEPS = [-3, -2, -1, 1, 2, 3];
const STYLE = `
.bones-view{position:relative;width:100%;height:100%;min-height:240px;background:#1e1f22;
  color:#ddd;font:12px system-ui,sans-serif;overflow:hidden;user-select:none}
.bones-view canvas{display:block;width:100%;height:100%}
.bones-view .bv-bar{position:absolute;left:0;right:0;bottom:0;display:flex;gap:6px;
  align-items:center;padding:4px 8px;background:rgba(20,20,24,.85);flex-wrap:wrap}
.bones-view .bv-bar input[type=range]{flex:1;min-width:80px}
.bones-view .bv-bar select,.bones-view .bv-bar button,.bones-view .bv-bar input{font:inherit}
.bones-view .bv-error{position:absolute;left:8px;right:8px;top:8px;padding:8px;
  background:#5a1d1d;color:#fff;white-space:pre-wrap;display:none;font-family:monospace}
.bones-view .bv-label{position:absolute;pointer-events:none;padding:1px 4px;
  background:rgba(0,0,0,.75);border-radius:3px;display:none}
.bones-view .bv-notes{position:absolute;right:8px;top:8px;max-width:45%;
  background:rgba(20,20,24,.85);padding:2px 6px}
.bones-view .bv-morphs{position:absolute;left:8px;top:8px;max-width:40%;
  background:rgba(20,20,24,.85);padding:2px 6px}
.bones-view .bv-morphs meter{width:6em;vertical-align:middle}
`;

function el(tag, attrs = {}, parent = null, first = false) {
  const node = document.createElement(tag);
  for (const [k, v] of Object.entries(attrs)) {
    if (k === "text") node.textContent = v; else node.setAttribute(k, v);
  }
  if (parent && first) parent.prepend(node);
  else if (parent) parent.appendChild(node);
  return node;
}

function toArrayBuffer(data) {
  if (data instanceof ArrayBuffer) return data;
  if (ArrayBuffer.isView(data)) {
    return data.buffer.slice(data.byteOffset, data.byteOffset + data.byteLength);
  }
  throw new Error("the glTF must be an ArrayBuffer or a typed array / DataView");
}

export function createViewer(THREE, container, options = {}) {
  const root = el("div", {class: "bones-view"}, container);
  if (!document.getElementById("bv-style")) {
    el("style", {id: "bv-style", text: STYLE}, document.head);
  }
  const renderer = new THREE.WebGLRenderer({antialias: true});
  renderer.setPixelRatio(Math.min(window.devicePixelRatio || 1, 2));
  root.appendChild(renderer.domElement);
  const errorBox = el("div", {class: "bv-error"}, root);
  const label = el("div", {class: "bv-label"}, root);
  const notesBox = el("details", {class: "bv-notes"}, root);
  notesBox.style.display = "none";
  const morphBox = el("details", {class: "bv-morphs"}, root);
  morphBox.style.display = "none";
  let morphMeters = [];

  const bar = el("div", {class: "bv-bar"}, root);
  const playButton = el("button", {title: "play / pause (space)", text: "❚❚"}, bar);
  const scrub = el("input", {type: "range", min: 0, max: 1, step: "any", value: 0,
                             title: "time"}, bar);
  const timeText = el("span", {text: "0.00 s"}, bar);
  const clipSelect = el("select", {title: "clip"}, bar);
  el("span", {text: "fade"}, bar);
  const fadeInput = el("input", {type: "number", min: 0, step: 0.1, value: 0.3,
                                 style: "width:4em", title: "crossfade (s)"}, bar);
  const speedSelect = el("select", {title: "speed"}, bar);
  for (const s of [0.1, 0.25, 0.5, 1, 1.5, 2, 4]) {
    el("option", {value: s, text: `${s}×`}, speedSelect);
  }
  speedSelect.value = "1";
  const toggles = {};
  for (const [key, text, on] of [["skeleton", "skeleton", true], ["mesh", "mesh", true],
                                 ["onion", "onion skin", false]]) {
    const lab = el("label", {}, bar);
    toggles[key] = el("input", {type: "checkbox"}, lab);
    toggles[key].checked = on;
    lab.appendChild(document.createTextNode(" " + text));
  }

  const scene = new THREE.Scene();
  scene.background = new THREE.Color(0x1e1f22);
  scene.add(new THREE.HemisphereLight(0xffffff, 0x444444, 2.0));
  const sun = new THREE.DirectionalLight(0xffffff, 2.0);
  sun.position.set(1, 2, 1.5);
  scene.add(sun);
  let camera = new THREE.PerspectiveCamera(40, 1, 0.01, 1000);
  let controls = null;
  const overlay = new THREE.Group();
  overlay.renderOrder = 10;
  scene.add(overlay);

  const state = {clip: null, time: 0, playing: true, speed: 1, fade: 0.3, selectedBone: null};
  const listeners = [];
  let meta = null, rigs = [], model = null, grid = null, nodes = [], duration = 0;
  let bounds = [[-1, -1, -1], [1, 1, 1]];
  let lastEmit = 0, framesDrawn = 0, firstFrameAt = null, disposed = false;
  const clock = new THREE.Clock();

  // --- loading ---------------------------------------------------------------------------

  // loadOptions: {instances: copies shown, keepCamera: keep the view of the last figure
  // (a reload of the same file) where it had the same dimension}.
  async function load(glb, figure, loadOptions = {}) {
    const instances = Math.max(1, loadOptions.instances || options.instances || 1);
    const gltf = await new THREE.GLTFLoader().parseAsync(toArrayBuffer(glb), "");
    const kept = loadOptions.keepCamera && controls && meta && meta.dim === figure.dim
      ? {camera: camera.clone(), target: controls.target.clone()} : null;
    clear();
    meta = figure;
    errorBox.style.display = "none";
    const J = meta.names.length;
    nodes = new Array(J);
    gltf.scene.traverse((obj) => {
      const a = gltf.parser.associations.get(obj);
      // a bone's node is an Object3D, or the Mesh itself where a rigid mesh hangs on it
      if (a && a.nodes !== undefined && a.nodes < J) nodes[a.nodes] = obj;
    });
    for (let j = 0; j < J; j++) {
      if (!nodes[j]) throw new Error(`bone ${j} (${meta.names[j]}) is not a node of the glTF`);
    }
    model = gltf.scene;
    const clips = gltf.animations;
    rigs = [rig(model, clips)];
    bounds = measure(clips);
    const size = span();
    const columns = Math.ceil(Math.sqrt(instances));
    for (let k = 1; k < instances; k++) {
      const copy = THREE.cloneSkinned(model);
      copy.position.set((k % columns) * size * 1.2, 0, Math.floor(k / columns) * size * 1.2);
      scene.add(copy);
      rigs.push(rig(copy, clips));
    }
    scene.add(model);
    clipSelect.replaceChildren();
    for (const c of clips) el("option", {value: c.name, text: c.name}, clipSelect);
    clipSelect.disabled = clips.length === 0;
    showNotes(meta.notes || []);
    showMorphs();
    frame(instances > 1 ? columns * size * 1.2 : 0);
    if (kept) {
      camera.copy(kept.camera);
      controls.target.copy(kept.target);
      controls.update();
      resize();
    }
    state.clip = null;
    if (clips.length) setClip(clips[0].name, 0);
    buildOverlay();
    update(0);
  }

  function rig(object, clips) {
    const mixer = new THREE.AnimationMixer(object);
    const actions = {};
    for (const c of clips) actions[c.name] = mixer.clipAction(c);
    return {object, mixer, actions};
  }

  function clear() {
    for (const r of rigs) {
      r.mixer.stopAllAction();
      r.mixer.uncacheRoot(r.object);
      scene.remove(r.object);
    }
    if (model) {
      model.traverse((o) => {
        if (o.geometry) o.geometry.dispose();
        for (const m of [].concat(o.material || [])) {
          if (m.map) m.map.dispose();
          m.dispose();
        }
      });
    }
    rigs = [];
    model = null;
    overlay.clear();
    if (grid) scene.remove(grid);
    grid = null;
  }

  // The box [[x, y, z], [x, y, z]] of every bone head and tip at rest and at 25 times of each
  // clip, and of the meshes as posed at rest and at 7 of those times (where they are small
  // enough to deform on the CPU quickly).
  function measure(clips) {
    const box = new THREE.Box3(), r = rigs[0], p = new THREE.Vector3();
    const meshes = [];
    r.object.traverse((o) => { if (o.isMesh) meshes.push(o); });
    const vertices = meshes.reduce((n, o) => n + o.geometry.attributes.position.count, 0);
    const joints = (withMeshes) => {
      r.object.updateMatrixWorld(true);
      for (let j = 0; j < nodes.length; j++) {
        const m = nodes[j].matrixWorld;
        box.expandByPoint(p.setFromMatrixPosition(m));
        box.expandByPoint(p.set(meta.lengths[j], 0, 0).applyMatrix4(m));
      }
      if (!withMeshes) return;
      for (const o of meshes) {              // skinned ones posed (and morphed) on the CPU
        if (!o.isSkinnedMesh) { box.expandByObject(o); continue; }
        o.skeleton.update();
        o.computeBoundingBox();
        box.union(o.boundingBox.clone().applyMatrix4(o.matrixWorld));
      }
    };
    joints(true);
    for (const clip of clips) {
      const action = r.actions[clip.name];
      action.reset().play();
      for (let k = 0; k <= 24; k++) {
        action.time = clip.duration * k / 24;
        r.mixer.update(0);
        joints(k % 4 === 0 && vertices * clips.length < 400000);
      }
      action.stop();
    }
    if (box.isEmpty() || box.getSize(p).length() < 1e-9) {
      box.expandByScalar(box.isEmpty() ? 0 : 1);
      if (box.isEmpty()) box.set(new THREE.Vector3(-1, -1, -1), new THREE.Vector3(1, 1, 1));
    }
    return [box.min.toArray(), box.max.toArray()];
  }

  function span() {
    const [lo, hi] = bounds;
    return Math.max(hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2], 1e-6);
  }

  function frame(extra) {
    const [lo, hi] = bounds;
    const centre = new THREE.Vector3((lo[0] + hi[0]) / 2 + extra / 2, (lo[1] + hi[1]) / 2,
                                     (lo[2] + hi[2]) / 2 + extra / 2);
    const radius = Math.max(span(), extra) * 0.6;
    if (controls) controls.dispose();
    const aspect = root.clientWidth / Math.max(1, root.clientHeight);
    if (meta.dim === 2) {
      camera = new THREE.OrthographicCamera(-radius * aspect, radius * aspect, radius, -radius,
                                            -radius * 100, radius * 100);
      camera.position.set(centre.x, centre.y, radius * 10);
    } else {
      camera = new THREE.PerspectiveCamera(40, aspect, radius / 100, radius * 200);
      const d = radius / Math.sin(THREE.MathUtils.degToRad(20)) * 1.1;
      const yaw = 0.6, pitch = 0.35;
      camera.position.set(centre.x + d * Math.cos(pitch) * Math.sin(yaw),
                          centre.y + d * Math.sin(pitch),
                          centre.z + d * Math.cos(pitch) * Math.cos(yaw));
      grid = new THREE.GridHelper(radius * 4, 20, 0x555555, 0x333333);
      grid.position.set(centre.x, lo[1], centre.z);
      scene.add(grid);
    }
    camera.lookAt(centre);
    controls = new THREE.OrbitControls(camera, renderer.domElement);
    controls.target.copy(centre);
    controls.enableRotate = meta.dim !== 2;
    controls.screenSpacePanning = true;
    controls.update();
    resize();
  }

  function showNotes(notes) {
    notesBox.replaceChildren();
    notesBox.style.display = notes.length ? "" : "none";
    el("summary", {text: `${notes.length} note(s) from the glTF export`}, notesBox);
    for (const n of notes) el("div", {text: n}, notesBox);
  }

  // A panel of each morph target's weight as it plays (three.js animates the weights).
  function showMorphs() {
    morphBox.replaceChildren();
    morphMeters = [];
    rigs[0].object.traverse((o) => {
      if (!o.isMesh || !o.morphTargetInfluences) return;
      const names = Object.entries(o.morphTargetDictionary || {});
      o.morphTargetInfluences.forEach((_, k) => {
        const row = el("div", {}, morphBox);
        const name = (names.find(([, i]) => i === k) || [`target ${k}`])[0];
        el("span", {text: `${o.name || "mesh"}: ${name} `}, row);
        morphMeters.push([o, k, el("meter", {min: 0, max: 1, value: 0}, row)]);
      });
    });
    morphBox.style.display = morphMeters.length ? "" : "none";
    el("summary", {text: `${morphMeters.length} morph target(s)`}, morphBox, true);
  }

  function showError(message) {
    errorBox.textContent = message;
    errorBox.style.display = "block";
    console.error(message);
  }

  // --- playback ----------------------------------------------------------------------------

  function clipNames() { return rigs.length ? Object.keys(rigs[0].actions) : []; }

  function setClip(name, fade = state.fade) {
    if (!rigs.length || !(name in rigs[0].actions) || name === state.clip) return;
    for (const r of rigs) {
      const next = r.actions[name], previous = state.clip && r.actions[state.clip];
      next.reset().play();
      if (previous && fade > 0) next.crossFadeFrom(previous, fade, false);
      else if (previous) previous.stop();
    }
    state.clip = name;
    clipSelect.value = name;
    duration = rigs[0].actions[name].getClip().duration;
    scrub.max = duration;
    notify(true);
  }

  function setTime(t) {
    if (!state.clip) return;
    const time = duration > 0 ? ((t % duration) + duration) % duration : 0;
    for (const r of rigs) {
      for (const a of Object.values(r.actions)) if (a !== r.actions[state.clip]) a.stop();
      const a = r.actions[state.clip];
      if (!a.isRunning()) a.reset().play();
      a.setEffectiveWeight(1);
      a.time = time;
      r.mixer.update(0);
    }
    update(0);
    notify(true);
  }

  function setPlaying(on) {
    state.playing = !!on;
    playButton.textContent = state.playing ? "❚❚" : "▶";
    notify(true);
  }

  function setSpeed(s) {
    state.speed = Number(s) || 0;
    speedSelect.value = String(state.speed);
    notify(true);
  }

  function setFade(seconds) {
    state.fade = Math.max(0, Number(seconds) || 0);
    fadeInput.value = String(state.fade);
    notify(true);
  }

  function selectBone(name) {
    state.selectedBone = name && meta && meta.names.includes(name) ? name : null;
    notify(true);
  }

  function currentTime() {
    return state.clip && rigs.length ? rigs[0].actions[state.clip].time : 0;
  }

  function onChange(callback) { listeners.push(callback); }

  function notify(now) {
    state.time = currentTime();
    const stamp = performance.now();
    if (!now && stamp - lastEmit < 200) return;
    lastEmit = stamp;
    for (const cb of listeners) cb({...state});
  }

  // --- the skeleton overlay and onion skin --------------------------------------------------

  function buildOverlay() {
    overlay.clear();
    const J = meta.names.length;
    const pairs = [];
    for (let j = 0; j < J; j++) {
      if (meta.parents[j] >= 0) pairs.push([meta.parents[j], j, false]);
      if (meta.lengths[j] > 0) pairs.push([j, j, true]);
    }
    overlay.userData.pairs = pairs;
    const make = (opacity) => {
      const geometry = new THREE.BufferGeometry();
      geometry.setAttribute("position", new THREE.BufferAttribute(
        new Float32Array(pairs.length * 6), 3));
      geometry.setAttribute("color", new THREE.BufferAttribute(
        new Float32Array(pairs.length * 6), 3));
      const lines = new THREE.LineSegments(geometry, new THREE.LineBasicMaterial(
        {vertexColors: true, depthTest: false, transparent: true, opacity}));
      lines.renderOrder = 10;
      lines.frustumCulled = false;
      overlay.add(lines);
      return lines;
    };
    overlay.userData.main = make(1);
    overlay.userData.ghosts = ONION_STEPS.map((s) => make(0.5 / Math.abs(s)));
    const joints = new THREE.BufferGeometry();
    joints.setAttribute("position", new THREE.BufferAttribute(new Float32Array(J * 3), 3));
    const points = new THREE.Points(joints, new THREE.PointsMaterial(
      {color: 0xffffff, size: 5, sizeAttenuation: false, depthTest: false}));
    points.renderOrder = 11;
    points.frustumCulled = false;
    overlay.add(points);
    overlay.userData.joints = points;
  }

  const tip = new THREE.Vector3();

  function jointPositions() {
    rigs[0].object.updateMatrixWorld(true);
    const out = new Float32Array(nodes.length * 6);
    for (let j = 0; j < nodes.length; j++) {
      const m = nodes[j].matrixWorld;
      tip.setFromMatrixPosition(m).toArray(out, 6 * j);
      tip.set(meta.lengths[j], 0, 0).applyMatrix4(m).toArray(out, 6 * j + 3);
    }
    return out;                                  // per bone: head xyz, tail xyz
  }

  function fillLines(lines, at, ghost) {
    const pos = lines.geometry.attributes.position.array;
    const col = lines.geometry.attributes.color.array;
    const selected = state.selectedBone ? meta.names.indexOf(state.selectedBone) : -1;
    overlay.userData.pairs.forEach(([a, b, isTail], k) => {
      for (let i = 0; i < 3; i++) {
        pos[6 * k + i] = at[6 * a + i];
        pos[6 * k + 3 + i] = at[6 * b + (isTail ? 3 : 0) + i];
      }
      const bone = isTail ? a : b;
      const head = ghost ? [0.6, 0.7, 1] : bone === selected ? SELECTED_HEAD : HEAD;
      const tail = ghost ? [0.6, 0.7, 1] : bone === selected ? SELECTED_TAIL : TAIL;
      col.set(head, 6 * k);
      col.set(tail, 6 * k + 3);
    });
    lines.geometry.attributes.position.needsUpdate = true;
    lines.geometry.attributes.color.needsUpdate = true;
  }

  function updateOverlay() {
    if (!overlay.userData.main) return;
    overlay.visible = toggles.skeleton.checked;
    const at = jointPositions();
    overlay.userData.positions = at;
    fillLines(overlay.userData.main, at, false);
    const jp = overlay.userData.joints.geometry.attributes.position.array;
    for (let j = 0; j < nodes.length; j++) jp.set(at.subarray(6 * j, 6 * j + 3), 3 * j);
    overlay.userData.joints.geometry.attributes.position.needsUpdate = true;
    const onion = toggles.onion.checked && state.clip && duration > 0;
    overlay.userData.ghosts.forEach((g) => { g.visible = !!onion; });
    if (!onion) return;
    const r = rigs[0], action = r.actions[state.clip], t0 = action.time;
    const step = Math.min(0.1, duration / 12);
    ONION_STEPS.forEach((s, k) => {
      action.time = Math.min(Math.max(t0 + s * step, 0), duration);
      r.mixer.update(0);
      fillLines(overlay.userData.ghosts[k], jointPositions(), true);
    });
    action.time = t0;
    r.mixer.update(0);
    r.object.updateMatrixWorld(true);
  }

  // --- hover and pick ----------------------------------------------------------------------

  function boneAt(x, y) {
    const at = overlay.userData.positions;
    if (!at || !overlay.visible) return -1;
    const w = root.clientWidth, h = root.clientHeight, v = new THREE.Vector3();
    let best = -1, bestDistance = 10 * 10;
    for (let j = 0; j < nodes.length; j++) {
      v.fromArray(at, 6 * j).project(camera);
      if (v.z < -1 || v.z > 1) continue;
      const dx = (v.x + 1) / 2 * w - x, dy = (1 - v.y) / 2 * h - y;
      if (dx * dx + dy * dy < bestDistance) { bestDistance = dx * dx + dy * dy; best = j; }
    }
    return best;
  }

  function pointer(event) {
    const box = renderer.domElement.getBoundingClientRect();
    return [event.clientX - box.left, event.clientY - box.top];
  }

  renderer.domElement.addEventListener("pointermove", (event) => {
    const [x, y] = pointer(event);
    const j = boneAt(x, y);
    label.style.display = j < 0 ? "none" : "block";
    if (j >= 0) {
      label.textContent = meta.names[j];
      label.style.left = `${x + 12}px`;
      label.style.top = `${y - 8}px`;
    }
  });
  renderer.domElement.addEventListener("click", (event) => {
    const j = boneAt(...pointer(event));
    selectBone(j < 0 ? null : meta.names[j]);
  });

  // --- controls ----------------------------------------------------------------------------

  playButton.addEventListener("click", () => setPlaying(!state.playing));
  clipSelect.addEventListener("change", () => setClip(clipSelect.value));
  speedSelect.addEventListener("change", () => setSpeed(speedSelect.value));
  fadeInput.addEventListener("change", () => setFade(fadeInput.value));
  scrub.addEventListener("input", () => { setPlaying(false); setTime(Number(scrub.value)); });
  toggles.mesh.addEventListener("change", () => {
    for (const r of rigs) r.object.traverse((o) => { if (o.isMesh) o.visible = toggles.mesh.checked; });
  });
  root.tabIndex = 0;
  root.addEventListener("keydown", (event) => {
    if (event.key === " ") { setPlaying(!state.playing); event.preventDefault(); }
  });

  // --- the frame loop ----------------------------------------------------------------------

  function resize() {
    const w = Math.max(1, root.clientWidth), h = Math.max(1, root.clientHeight);
    renderer.setSize(w, h, false);
    if (camera.isPerspectiveCamera) camera.aspect = w / h;
    else if (camera.isOrthographicCamera) {
      const half = (camera.top - camera.bottom) / 2;
      camera.left = -half * w / h;
      camera.right = half * w / h;
    }
    camera.updateProjectionMatrix();
  }
  const observer = new ResizeObserver(resize);
  observer.observe(root);

  function update(dt) {
    if (state.playing && dt > 0) for (const r of rigs) r.mixer.update(dt * state.speed);
    updateOverlay();
    if (morphBox.open) {
      for (const [mesh, k, meter] of morphMeters) meter.value = mesh.morphTargetInfluences[k];
    }
    if (state.clip) {
      const t = currentTime();
      scrub.value = t;
      timeText.textContent = `${t.toFixed(2)} s`;
    }
  }

  function tick() {
    if (disposed) return;
    requestAnimationFrame(tick);
    const dt = Math.min(clock.getDelta(), 0.1);
    if (!model) return;
    update(dt);
    if (controls) controls.update();
    renderer.render(scene, camera);
    framesDrawn += 1;
    if (firstFrameAt === null) firstFrameAt = performance.now();
    if (state.playing) notify(false);
  }
  requestAnimationFrame(tick);

  // --- test hooks --------------------------------------------------------------------------

  // Holds the primary rig at `clip`, time t while `work` runs, then puts playback back.
  function posed(clip, times, work) {
    const r = rigs[0];
    if (!(clip in r.actions)) throw new Error(`no clip ${clip}`);
    const saved = {clip: state.clip, time: currentTime()};
    r.mixer.stopAllAction();
    const action = r.actions[clip];
    action.reset().play();
    const out = times.map((t) => {
      action.time = t;
      r.mixer.update(0);
      r.object.updateMatrixWorld(true);
      return work();
    });
    r.mixer.stopAllAction();
    if (saved.clip) {
      r.actions[saved.clip].reset().play();
      r.actions[saved.clip].time = saved.time;
      r.mixer.update(0);
    }
    return out;
  }

  // World matrices of every bone at each time: [[J × 16 numbers, column-major]...].
  function sample(clip, times) {
    return posed(clip, times, () => nodes.flatMap((n) => n.matrixWorld.toArray()));
  }

  // Each mesh of the primary figure with morph targets at each time: [[{name, weights,
  // vertices}...]...], its target weights and its vertices as three.js deforms them on the
  // CPU (morphs, then skinning; world coordinates, 3 numbers per vertex).
  function morphed(clip, times) {
    const meshes = [];
    rigs[0].object.traverse((o) => { if (o.isMesh && o.morphTargetInfluences) meshes.push(o); });
    const v = new THREE.Vector3();
    return posed(clip, times, () => meshes.map((mesh) => {
      if (mesh.isSkinnedMesh) mesh.skeleton.update();
      const count = mesh.geometry.attributes.position.count;
      const vertices = new Array(count * 3);
      for (let i = 0; i < count; i++) {
        mesh.getVertexPosition(i, v).applyMatrix4(mesh.matrixWorld).toArray(vertices, 3 * i);
      }
      return {name: mesh.name, weights: Array.from(mesh.morphTargetInfluences), vertices};
    }));
  }

  // The meshes in plain white on black at `clip`, time t under the 4×4 view-projection `vp`
  // (16 numbers, column-major), as base64 RGBA rows, bottom row first.
  function silhouette(clip, t, vp, width, height) {
    const cam = new THREE.Camera();
    cam.projectionMatrix.fromArray(vp);
    cam.projectionMatrixInverse.copy(cam.projectionMatrix).invert();
    cam.matrixAutoUpdate = false;
    cam.matrixWorldAutoUpdate = false;
    const target = new THREE.WebGLRenderTarget(width, height);
    const white = new THREE.MeshBasicMaterial({color: 0xffffff, side: THREE.DoubleSide});
    const hidden = [overlay, grid, ...rigs.slice(1).map((r) => r.object)].filter(Boolean);
    const shown = hidden.map((o) => o.visible);
    const background = scene.background;
    const pixels = new Uint8Array(width * height * 4);
    posed(clip, [t], () => {
      hidden.forEach((o) => { o.visible = false; });
      scene.background = new THREE.Color(0x000000);
      scene.overrideMaterial = white;
      renderer.setRenderTarget(target);
      renderer.render(scene, cam);
      renderer.readRenderTargetPixels(target, 0, 0, width, height, pixels);
      renderer.setRenderTarget(null);
      scene.overrideMaterial = null;
      scene.background = background;
      hidden.forEach((o, k) => { o.visible = shown[k]; });
    });
    target.dispose();
    white.dispose();
    let text = "";
    for (let i = 0; i < pixels.length; i += 0x8000) {
      text += String.fromCharCode.apply(null, pixels.subarray(i, i + 0x8000));
    }
    return btoa(text);
  }

  function dispose() {
    disposed = true;
    observer.disconnect();
    clear();
    if (controls) controls.dispose();
    renderer.dispose();
    root.remove();
  }

  return {
    load, showError, setClip, setTime, setPlaying, setSpeed, setFade, selectBone, onChange,
    dispose,
    sample, silhouette, morphed, clipNames,
    play: () => setPlaying(true),
    pause: () => setPlaying(false),
    state: () => ({...state, time: currentTime()}),
    // for tests: what is on screen
    get camera() { return camera.type; },
    get cameraPosition() { return camera.position.toArray(); },
    get bounds() { return bounds; },
    fading: () => !!state.clip && rigs.length > 0 && Object.entries(rigs[0].actions).some(
      ([name, a]) => name !== state.clip && a.isRunning() && a.getEffectiveWeight() > 0),
    ghostsShown: () => (overlay.userData.ghosts || []).filter((g) => g.visible).length,
    jointOnScreen: (j) => {
      const v = new THREE.Vector3().fromArray(overlay.userData.positions, 6 * j).project(camera);
      const box = renderer.domElement.getBoundingClientRect();
      return [box.left + (v.x + 1) / 2 * box.width, box.top + (1 - v.y) / 2 * box.height,
              meta.names[j]];
    },
    get framesDrawn() { return framesDrawn; },
    get firstFrameAt() { return firstFrameAt; },
    get instances() { return rigs.length; },
  };
}
