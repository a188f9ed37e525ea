"""The replay's HTML page: meshcat's viewer, the page template and the app that drives it.

:func:`page` fills the template with the viewer's source (:func:`meshcat_viewer_js`), the
replay's data as JSON and the app: a small script that loads the meshes and keyframe tracks
into meshcat's viewer and adds the legend, the play button, the speed and the time slider.
A URL fragment ``#t=0.2`` (or ``#t=end``) opens the page paused at that time.
"""

from __future__ import annotations

import html
import importlib.util
import json
from pathlib import Path as FsPath
from typing import Any

from reftraj.errors import ConfigError

__all__ = ["meshcat_viewer_js", "page"]


def meshcat_viewer_js() -> str:
    """The source of meshcat's browser viewer (``main.min.js``).

    About 850 kB, read from the installed ``meshcat`` package without importing it (its server
    needs zmq and IPython).

    Raises:
        ConfigError: meshcat is not installed (``pip install "reftraj[viz]"``).
    """
    spec = importlib.util.find_spec("meshcat")
    roots = list(spec.submodule_search_locations or []) if spec is not None else []
    for root in roots:
        js = FsPath(root) / "viewer" / "dist" / "main.min.js"
        if js.is_file():
            return js.read_text(encoding="utf-8")
    raise ConfigError(
        "the HTML replay embeds meshcat's viewer, but the meshcat package "
        + ("has no viewer/dist/main.min.js" if roots else "is not installed")
        + "; install the viz extra: pip install 'reftraj[viz]'",
        input="meshcat",
    )


def _script_json(data: Any) -> str:
    """JSON safe inside a <script> element."""
    return json.dumps(data, separators=(",", ":")).replace("</", "<\\/")


def page(data: dict[str, Any], viewer_js: str) -> str:
    """The replay's page: the template filled with ``viewer_js``, ``data`` and the app.

    ``data`` is the replay as :mod:`reftraj.viz.replay` describes it (meshes, objects,
    keyframe tracks, camera, legend, title); ``viewer_js`` is meshcat's viewer
    (:func:`meshcat_viewer_js`). Everything is inlined, so the page needs neither a server nor
    a network.
    """
    title = html.escape(str(data["title"]))
    return (
        _TEMPLATE.replace("@TITLE@", title)
        .replace("@VIEWER_JS@", viewer_js)
        .replace("@DATA@", _script_json(data))
        .replace("@APP_JS@", _APP_JS)
    )


_TEMPLATE = """<!DOCTYPE html>
<html lang="en">
<head>
<meta charset="utf-8">
<title>@TITLE@</title>
<style>
body { margin: 0; font: 13px/1.35 system-ui, sans-serif; }
#meshcat-pane { width: 100vw; height: 100vh; overflow: hidden; }
#reftraj-panel { position: absolute; left: 10px; top: 10px; background: rgba(255,255,255,0.9);
  border-radius: 6px; padding: 8px 10px; box-shadow: 0 1px 4px rgba(0,0,0,0.3);
  max-width: 360px; }
#reftraj-panel h1 { font-size: 14px; margin: 0 0 6px 0; }
#reftraj-panel label { display: block; white-space: nowrap; cursor: pointer; }
#reftraj-panel .swatch { display: inline-block; width: 12px; height: 12px;
  border-radius: 2px; vertical-align: -1px; margin-right: 4px; }
#reftraj-panel .row { margin-top: 6px; display: flex; align-items: center; gap: 6px; }
#reftraj-time { font-variant-numeric: tabular-nums; min-width: 110px; }
#reftraj-panel .hint { color: #555; font-size: 11px; margin-top: 6px; }
</style>
</head>
<body>
<div id="meshcat-pane"></div>
<div id="reftraj-panel">
  <h1 id="reftraj-title">@TITLE@</h1>
  <div id="reftraj-legend"></div>
  <div class="row">
    <button id="reftraj-play">pause</button>
    <input id="reftraj-slider" type="range" min="0" max="1000" value="0" style="flex: 1">
  </div>
  <div class="row">
    <span id="reftraj-time">t = 0.000 s</span>
    <label style="display: inline">speed <select id="reftraj-speed">
      <option value="1">1x (real time)</option>
      <option value="0.25" selected>0.25x</option>
      <option value="0.1">0.1x</option>
      <option value="0.02">0.02x</option>
    </select></label>
  </div>
  <div class="hint">Drag: orbit, scroll: zoom, right-drag: pan. Click a name to show it
  alone, tick the boxes to compare.</div>
</div>
<script>@VIEWER_JS@</script>
<script id="reftraj-data" type="application/json">@DATA@</script>
<script>@APP_JS@</script>
</body>
</html>
"""

_APP_JS = r"""
(function () {
  const D = JSON.parse(document.getElementById("reftraj-data").textContent);
  const viewer = new MeshCat.Viewer(document.getElementById("meshcat-pane"));
  window.reftrajViewer = viewer;
  let uid = 0;
  const uuid = () => "00000000-0000-4000-8000-" + String(++uid).padStart(12, "0");
  for (const o of D.objects) {
    const m = D.meshes[o.mesh], g = uuid(), mat = uuid();
    const transparent = o.opacity < 1;
    viewer.handle_command({type: "set_object", path: o.path, object: {
      metadata: {version: 4.5, type: "Object"},
      geometries: [{uuid: g, type: "BufferGeometry", data: {
        attributes: {position: {itemSize: 3, type: "Float32Array", array: m.v, normalized: false}},
        index: {type: "Uint32Array", array: m.f}}}],
      materials: [{uuid: mat, type: "MeshPhongMaterial", color: parseInt(o.color.slice(1), 16),
        side: 2, transparent: transparent, opacity: o.opacity, depthWrite: !transparent,
        shininess: 30}],
      object: {uuid: uuid(), type: "Mesh", geometry: g, material: mat, matrix: o.matrix}}});
  }
  if (D.has_ground) viewer.set_property(["Grid"], "visible", false);
  const animations = D.tracks.map((t) => ({path: t.path, clip: {fps: 1, name: "default",
    uuid: uuid(), tracks: [
      {name: ".position", type: "vector3", times: t.times, values: t.position},
      {name: ".quaternion", type: "quaternion", times: t.times, values: t.quaternion}]}}));
  viewer.handle_command({type: "set_animation", animations: animations,
    options: {play: false, loopMode: 2200, repetitions: 1, clampWhenFinished: true}});
  const anim = viewer.animator;
  for (const a of anim.actions) a.play();
  anim.seek(0);

  // camera: taken out of meshcat's frames into three.js's y-up world (the scene node turns
  // z-up into y-up: (x, y, z) -> (x, z, -y)), orbiting around the task's centre
  const yup = (p) => [p[0], p[2], -p[1]];
  const cam = viewer.camera;
  viewer.controls.dispose();
  if (cam.parent) cam.parent.remove(cam);
  cam.up.set(0, 1, 0);
  cam.position.set(...yup(D.camera.eye));
  cam.fov = 45;
  viewer.set_camera(cam);
  viewer.controls.target.set(...yup(D.camera.target));
  viewer.controls.update();
  viewer.set_3d_pane_size();

  // legend: one checkbox per method; clicking a name shows it alone
  const legend = document.getElementById("reftraj-legend");
  const show = (key, on) => viewer.set_property(key.split("/").filter((s) => s), "visible", on);
  const rows = [];
  const addRow = (key, color, text, on) => {
    const label = document.createElement("label");
    const box = document.createElement("input");
    box.type = "checkbox"; box.checked = on; box.dataset.key = key;
    box.addEventListener("change", () => { show(key, box.checked); viewer.set_dirty(); });
    const name = document.createElement("span");
    name.innerHTML = '<span class="swatch" style="background:' + color + '"></span>' + text;
    name.addEventListener("click", (ev) => {
      ev.preventDefault();
      for (const r of rows) {
        if (r.dataset.method) { r.checked = r === box; show(r.dataset.key, r.checked); }
      }
      viewer.set_dirty();
    });
    label.appendChild(box); label.appendChild(name); legend.appendChild(label);
    rows.push(box);
    show(key, on);
    return box;
  };
  for (const m of D.legend) {
    const what = " (" + m.duration.toFixed(3) + " s recorded, the final rest included)";
    const box = addRow(m.key, m.color, m.name + what, true);
    box.dataset.method = "1";
  }
  addRow("/reftraj/goal", "#2ca02c", "goal", true);
  if (D.has_reference) addRow("/reftraj/reference", "#444444", "reference path (tcp)", true);

  // playback: all motions from t = 0 together, holding their last pose; loops after a pause
  const slider = document.getElementById("reftraj-slider");
  const button = document.getElementById("reftraj-play");
  const speed = document.getElementById("reftraj-speed");
  const label = document.getElementById("reftraj-time");
  let t = 0, playing = true, last = null, hold = 0;
  const setTime = (x) => {
    t = Math.max(0, Math.min(D.duration, x));
    anim.seek(t);
    slider.value = D.duration > 0 ? Math.round(1000 * t / D.duration) : 0;
    label.textContent = "t = " + t.toFixed(3) + " s / " + D.duration.toFixed(3) + " s";
  };
  button.addEventListener("click", () => {
    playing = !playing; last = null; hold = 0;
    if (playing && t >= D.duration) setTime(0);
    button.textContent = playing ? "pause" : "play";
  });
  slider.addEventListener("input", () => {
    playing = false; button.textContent = "play";
    setTime(D.duration * slider.value / 1000);
  });
  const frame = (now) => {
    if (playing) {
      if (last !== null) {
        const dt = (now - last) / 1000;
        if (t >= D.duration) { hold += dt; if (hold > 1.0) { hold = 0; setTime(0); } }
        else setTime(t + dt * parseFloat(speed.value));
      }
      last = now;
    }
    requestAnimationFrame(frame);
  };
  setTime(0);
  // replay.html#t=0.2 opens paused at 0.2 s (#t=end: at the end), for screenshots and links
  const at = /[#&]t=([0-9.]+|end)/.exec(location.hash);
  if (at) {
    playing = false; button.textContent = "play";
    setTime(at[1] === "end" ? D.duration : parseFloat(at[1]));
  }
  requestAnimationFrame(frame);
  window.reftrajSeek = (x) => { playing = false; button.textContent = "play"; setTime(x); };
})();
"""
