// The anywidget front end of bones.show: the viewer driven by the model's traits, and the
// viewer's state (time, clip, playing, speed, selected bone) written back to them.
// Traits: glb (bytes), meta (dict), clip, time, playing, speed, fade,
// selected_bone, height (pixels).

async function render({model, el}) {
  const THREE = await loadThree();
  const box = document.createElement("div");
  box.style.height = `${model.get("height") || 480}px`;
  el.appendChild(box);
  const viewer = createViewer(THREE, box);
  el.bonesView = viewer;
  let applying = false;

  const load = async () => {
    await viewer.load(model.get("glb"), model.get("meta"));
    applying = true;
    viewer.setSpeed(model.get("speed"));
    viewer.setFade(model.get("fade"));
    if (model.get("clip")) viewer.setClip(model.get("clip"), 0);
    viewer.setTime(model.get("time"));
    viewer.setPlaying(model.get("playing"));
    viewer.selectBone(model.get("selected_bone") || null);
    applying = false;
    push(viewer.state());
  };

  const push = (s) => {
    if (applying) return;
    model.set("time", s.time);
    model.set("clip", s.clip || "");
    model.set("playing", s.playing);
    model.set("speed", s.speed);
    model.set("fade", s.fade);
    model.set("selected_bone", s.selectedBone || "");
    model.save_changes();
  };

  const from = (name, apply) => model.on(`change:${name}`, () => {
    applying = true;
    try { apply(model.get(name)); } finally { applying = false; }
    push(viewer.state());
  });
  from("clip", (c) => viewer.setClip(c));
  from("time", (t) => { if (Math.abs(t - viewer.state().time) > 1e-9) viewer.setTime(t); });
  from("playing", (p) => viewer.setPlaying(p));
  from("speed", (s) => viewer.setSpeed(s));
  from("fade", (f) => viewer.setFade(f));
  from("selected_bone", (b) => viewer.selectBone(b || null));
  model.on("change:height", () => { box.style.height = `${model.get("height") || 480}px`; });
  model.on("change:glb", load);
  viewer.onChange(push);
  try {
    await load();
  } catch (e) {
    viewer.showError(String(e && e.message || e));
  }
  return () => viewer.dispose();
}

export default {render};
