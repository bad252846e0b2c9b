"""A self-contained interactive 3D view of a world, a plan or a flight (one HTML file).

The page holds its data as JSON and draws it on a ``<canvas>`` with a small painter's-
algorithm renderer written inline: no network access, no library, any modern browser.
Drag to rotate, wheel to zoom, the slider (for flights) to step through the trajectory.

After the first complete drawing the page sets ``document.title`` to end in
``"- drawn"``, ``data-drawn="1"`` and the plan's cell count on ``<body>``, and fills
``#apmdp-status``; a script error is written into ``#apmdp-errors``. Tests and other tools
can read these markers from the DOM.
"""

from __future__ import annotations

import html
import json
import os
from collections.abc import Sequence
from typing import Any

from apmdp._fileio import atomic_write_text
from apmdp.viz.scene import scene_of

__all__ = ["Frame", "html_page", "save_html"]

Cell = tuple[int, int, int]
Frame = dict[str, Any]

_TEMPLATE = """<!DOCTYPE html>
<html lang="en">
<head>
<meta charset="utf-8">
<title>__TITLE__</title>
<style>
  html, body { margin: 0; height: 100%; font: 13px/1.35 system-ui, sans-serif; color: #222; }
  body { display: flex; background: #fafaf7; }
  #view { flex: 1; position: relative; min-width: 0; }
  canvas { width: 100%; height: 100%; display: block; cursor: grab; }
  #side { width: 300px; padding: 12px 14px; overflow: auto; border-left: 1px solid #ddd;
          background: #fff; }
  h1 { font-size: 15px; margin: 0 0 6px; }
  code { font-size: 12px; background: #f2f2ee; padding: 1px 3px; border-radius: 3px; }
  .muted { color: #666; }
  #apmdp-errors { color: #b00020; white-space: pre-wrap; }
  ol { padding-left: 22px; margin: 4px 0; }
  li.slip { color: #b00020; }
  li.now { font-weight: bold; }
  .key span { display: inline-block; width: 10px; height: 10px; margin-right: 4px;
              vertical-align: -1px; border: 1px solid #444; }
  button { font: inherit; }
</style>
</head>
<body data-drawn="0">
<div id="view"><canvas id="apmdp-canvas"></canvas></div>
<div id="side">
  <h1 id="apmdp-heading"></h1>
  <div id="apmdp-task"></div>
  <p id="apmdp-status" class="muted">drawing...</p>
  <div id="apmdp-errors"></div>
  <div id="apmdp-player" hidden>
    <button id="apmdp-play" type="button">pause</button>
    <input id="apmdp-step" type="range" min="0" value="0" style="width: 170px">
    <span id="apmdp-step-text"></span>
  </div>
  <div id="apmdp-steps"></div>
  <p class="key muted"><span style="background:#1b9e3b"></span>start
    <span style="background:#e0102f"></span>end
    <span style="background:#ffd400"></span>landmark
    <span style="background:#00bcd4"></span>opening between floors
    <span style="background:#55575c"></span>wall
    <span style="background:#ff9800"></span>slip</p>
  <p class="muted">Drag to rotate, wheel to zoom, double-click to reset.</p>
</div>
<script id="apmdp-data" type="application/json">__DATA__</script>
<script>
"use strict";
(function () {
  const errors = document.getElementById("apmdp-errors");
  window.addEventListener("error", function (ev) {
    errors.textContent += "error: " + ev.message + "\\n";
    document.body.dataset.errors = "1";
  });
  const D = JSON.parse(document.getElementById("apmdp-data").textContent);
  const S = D.scene;
  const canvas = document.getElementById("apmdp-canvas");
  const ctx = canvas.getContext("2d");
  const NX = S.shape[0], NY = S.shape[1], NZ = S.shape[2];
  const HZ = Math.max(1.0, 0.6 * Math.max(NX, NY) / Math.max(NZ - 1, 1));
  const C = [(NX + 1) / 2, (NY + 1) / 2, (NZ - 1) * HZ / 2];
  const view = { yaw: -0.62, pitch: 0.78, zoom: 1.0 };
  const frames = D.frames || [];
  let frame = frames.length ? 0 : -1;
  let playing = frames.length > 0;

  document.getElementById("apmdp-heading").textContent = D.title;
  const task = document.getElementById("apmdp-task");
  if (D.formula) {
    const p = document.createElement("p");
    p.innerHTML = "task: <code></code>";
    p.querySelector("code").textContent = D.formula;
    task.appendChild(p);
  }
  if (D.command) {
    const p = document.createElement("p");
    p.className = "muted";
    p.textContent = "\\u201c" + D.command + "\\u201d";
    task.insertBefore(p, task.firstChild);
  }

  function h(z) { return (z - 1) * HZ; }
  function project(x, y, z3) {
    const px = x - C[0], py = y - C[1], pz = z3 - C[2];
    const cy = Math.cos(view.yaw), sy = Math.sin(view.yaw);
    const x1 = px * cy - py * sy, y1 = px * sy + py * cy;
    const cp = Math.cos(view.pitch), sp = Math.sin(view.pitch);
    const up = pz * cp + y1 * sp, depth = y1 * cp - pz * sp;
    const W = canvas.width, H = canvas.height;
    const ext = Math.hypot(NX, NY, (NZ - 1) * HZ) * 1.02;
    const s = view.zoom * Math.min(W, H) / ext;
    return [W / 2 + s * x1, H / 2 - s * up, depth];
  }

  // quads: [points (world), fill, alpha, stroke]
  const quads = [];
  const rooms = {};
  for (const r of S.rooms) rooms[r.room] = r;
  for (const r of S.rects) {
    const [x0, y0, x1, y1, z, room, colour, outline] = r;
    const zz = h(z);
    quads.push({
      pts: [[x0 - 0.5, y0 - 0.5, zz], [x1 + 0.5, y0 - 0.5, zz],
            [x1 + 0.5, y1 + 0.5, zz], [x0 - 0.5, y1 + 0.5, zz]],
      fill: colour, alpha: room === 0 ? 0.2 : 0.8, stroke: outline ? "#333" : null, z: z,
    });
  }
  for (const v of S.links) {
    const [x0, y0, x1, y1, z, between] = v;
    if (!between) continue;
    const a = h(z), b = h(z + 1);
    const xa = x0 - 0.5, xb = x1 + 0.5, ya = y0 - 0.5, yb = y1 + 0.5;
    const area = (x1 - x0 + 1) * (y1 - y0 + 1);
    const alpha = 0.16 * Math.min(1, 8 / area) + 0.04;
    for (const [p, q] of [[[xa, ya], [xb, ya]], [[xb, ya], [xb, yb]],
                          [[xb, yb], [xa, yb]], [[xa, yb], [xa, ya]]]) {
      quads.push({ pts: [[p[0], p[1], a], [q[0], q[1], a], [q[0], q[1], b], [p[0], p[1], b]],
                   fill: "#00bcd4", alpha: alpha, stroke: "#00bcd4", z: z + 0.5 });
    }
  }

  function poly(pts) {
    ctx.beginPath();
    pts.forEach(function (p, i) { if (i) ctx.lineTo(p[0], p[1]); else ctx.moveTo(p[0], p[1]); });
    ctx.closePath();
  }
  function text(str, p, opts) {
    ctx.font = (opts.bold ? "bold " : "") + (opts.size || 11) + "px system-ui, sans-serif";
    ctx.fillStyle = opts.colour || "#111";
    ctx.textAlign = opts.align || "center";
    ctx.textBaseline = "middle";
    ctx.fillText(str, p[0], p[1]);
  }
  function star(p, r) {
    ctx.beginPath();
    for (let i = 0; i < 10; i++) {
      const a = -Math.PI / 2 + i * Math.PI / 5, rr = i % 2 ? r * 0.45 : r;
      const x = p[0] + rr * Math.cos(a), y = p[1] + rr * Math.sin(a);
      if (i) ctx.lineTo(x, y); else ctx.moveTo(x, y);
    }
    ctx.closePath();
    ctx.fillStyle = "#ffd400"; ctx.fill();
    ctx.strokeStyle = "#222"; ctx.lineWidth = 1; ctx.stroke();
  }
  function path(cells, colour, width) {
    if (cells.length < 1) return;
    const pts = cells.map(function (c) { return project(c[0], c[1], h(c[2]) + 0.02); });
    ctx.lineJoin = "round"; ctx.lineCap = "round";
    for (const [col, w] of [["#fff", width + 2.5], [colour, width]]) {
      ctx.beginPath();
      pts.forEach(function (p, i) { if (i) ctx.lineTo(p[0], p[1]); else ctx.moveTo(p[0], p[1]); });
      ctx.strokeStyle = col; ctx.lineWidth = w; ctx.stroke();
    }
    return pts;
  }
  function dot(p, r, fill) {
    ctx.beginPath(); ctx.arc(p[0], p[1], r, 0, 2 * Math.PI);
    ctx.fillStyle = fill; ctx.fill(); ctx.strokeStyle = "#fff"; ctx.lineWidth = 1.5; ctx.stroke();
  }

  function draw() {
    const dpr = window.devicePixelRatio || 1;
    const rect = canvas.getBoundingClientRect();
    const W = Math.max(200, Math.round(rect.width * dpr));
    const H = Math.max(200, Math.round(rect.height * dpr));
    if (canvas.width !== W || canvas.height !== H) { canvas.width = W; canvas.height = H; }
    ctx.setTransform(1, 0, 0, 1, 0, 0);
    ctx.clearRect(0, 0, W, H);
    const items = quads.map(function (q) {
      const pts = q.pts.map(function (p) { return project(p[0], p[1], p[2]); });
      let d = 0; for (const p of pts) d += p[2];
      return { q: q, pts: pts, d: d / pts.length };
    });
    items.sort(function (a, b) { return b.d - a.d; });
    for (const it of items) {
      poly(it.pts);
      ctx.globalAlpha = it.q.alpha; ctx.fillStyle = it.q.fill; ctx.fill();
      ctx.globalAlpha = 1;
      if (it.q.stroke) { ctx.strokeStyle = it.q.stroke; ctx.lineWidth = 0.8; ctx.stroke(); }
    }
    for (const r of S.rooms) {
      const p = project(r.centre[0], r.centre[1], h(r.centre[2]));
      if (r.names.length) {
        text(r.names.map(function (n) { return n.replace(/_room$/, ""); }).join("/"), p,
             { bold: true });
      } else if (S.rooms.length <= 60) {
        text(String(r.room), p, { colour: "#555", size: 10 });
      }
    }
    for (const m of S.landmarks) {
      for (const c of m.cells) star(project(c[0], c[1], h(c[2])), 9);
      const c = m.cells[0];
      const p = project(c[0], c[1], h(c[2]));
      text(m.name.replace("landmark_", "L"), [p[0] + 12, p[1] - 8], { bold: true, align: "left" });
    }
    for (let z = 1; z <= NZ; z++) {
      const f = S.layer_floor[z - 1];
      const p = project(NX + 0.7, 0.3, h(z));
      text("z=" + z + (f ? " (F" + f + ")" : ""), p, { colour: "#555", size: 10, align: "left" });
    }
    const cells = D.cells || [];
    if (cells.length) {
      const pts = path(cells, "#111", 3);
      if (pts.length <= 30) for (let i = 1; i < pts.length - 1; i++) dot(pts[i], 2.2, "#111");
      dot(pts[0], 6, "#1b9e3b");
      dot(pts[pts.length - 1], 6, "#e0102f");
    }
    if (frame >= 0) {
      const trail = frames.slice(0, frame + 1).map(function (f) { return f.cell; });
      path(trail, "#d81b60", 3);
      dot(project(trail[0][0], trail[0][1], h(trail[0][2]) + 0.02), 6, "#1b9e3b");
      for (let k = 1; k <= frame; k++) {
        if (!frames[k].slipped) continue;
        const c = frames[k].cell;
        dot(project(c[0], c[1], h(c[2]) + 0.02), 4, "#ff9800");  // where a move slipped
      }
      const now = project(trail[trail.length - 1][0], trail[trail.length - 1][1],
                          h(trail[trail.length - 1][2]) + 0.02);
      dot(now, 8, frames[frame].slipped ? "#ff9800" : "#d81b60");
    }
  }

  // side panel: the steps
  const steps = document.getElementById("apmdp-steps");
  const list = document.createElement("ol");
  list.start = frames.length ? 0 : 1;
  if (frames.length) {
    frames.forEach(function (f) {
      const li = document.createElement("li");
      li.textContent = f.text;
      if (f.slipped) li.className = "slip";
      list.appendChild(li);
    });
  } else {
    (D.actions || []).forEach(function (a, i) {
      const li = document.createElement("li");
      const c = D.cells[i + 1];
      li.textContent = a + " \\u2192 (" + c.join(", ") + ")";
      list.appendChild(li);
    });
  }
  steps.appendChild(list);

  const slider = document.getElementById("apmdp-step");
  const stepText = document.getElementById("apmdp-step-text");
  const play = document.getElementById("apmdp-play");
  function showFrame(i) {
    frame = i;
    slider.value = String(i);
    stepText.textContent = "step " + i + " / " + (frames.length - 1);
    Array.prototype.forEach.call(list.children, function (li, k) {
      li.classList.toggle("now", k === i);
    });
    draw();
  }
  if (frames.length) {
    document.getElementById("apmdp-player").hidden = false;
    slider.max = String(frames.length - 1);
    slider.addEventListener("input", function () { playing = false; play.textContent = "play";
                                                    showFrame(Number(slider.value)); });
    play.addEventListener("click", function () {
      playing = !playing; play.textContent = playing ? "pause" : "play";
      if (playing && frame >= frames.length - 1) showFrame(0);
    });
    setInterval(function () {
      if (playing) {
        if (frame < frames.length - 1) showFrame(frame + 1);
        else { playing = false; play.textContent = "play"; }
      }
    }, 450);
  }

  // interaction
  let drag = null;
  canvas.addEventListener("mousedown", function (e) { drag = [e.clientX, e.clientY]; });
  window.addEventListener("mouseup", function () { drag = null; });
  window.addEventListener("mousemove", function (e) {
    if (!drag) return;
    view.yaw += (e.clientX - drag[0]) * 0.01;
    view.pitch = Math.max(0.05, Math.min(1.55, view.pitch + (e.clientY - drag[1]) * 0.01));
    drag = [e.clientX, e.clientY];
    draw();
  });
  canvas.addEventListener("wheel", function (e) {
    e.preventDefault();
    view.zoom = Math.max(0.2, Math.min(8, view.zoom * Math.exp(-e.deltaY * 0.001)));
    draw();
  }, { passive: false });
  canvas.addEventListener("dblclick", function () {
    view.yaw = -0.62; view.pitch = 0.78; view.zoom = 1; draw();
  });
  window.addEventListener("resize", draw);

  if (frames.length) showFrame(0); else draw();
  const n = (D.cells || []).length;
  const status = document.getElementById("apmdp-status");
  status.textContent = "drawn: " + S.rects.length + " tiles, " +
    (n ? "plan of " + (n - 1) + " moves" : "no plan") +
    (frames.length ? ", flight of " + (frames.length - 1) + " steps" : "");
  document.body.dataset.planCells = String(n);
  document.body.dataset.frames = String(frames.length);
  document.body.dataset.drawn = "1";
  document.title = document.title + " - drawn";
})();
</script>
</body>
</html>
"""


def _json_for_script(data: Any) -> str:
    """JSON safe inside a ``<script>`` element (no ``</script>``, no ``<!--``)."""
    text = json.dumps(data, separators=(",", ":"))
    return text.replace("<", "\\u003c").replace(">", "\\u003e").replace("&", "\\u0026")


def html_page(
    world: Any,
    *,
    cells: Sequence[Cell] | None = None,
    actions: Sequence[str] | None = None,
    title: str | None = None,
    formula: str | None = None,
    command: str | None = None,
    frames: Sequence[Frame] | None = None,
) -> str:
    """The HTML text of the 3D viewer.

    Args:
        world: The world.
        cells: A plan's cells (from the start), drawn as a path.
        actions: The plan's actions (listed beside the view).
        title: The heading and page title.
        formula: The task, shown as text.
        command: The English command, shown as text.
        frames: A flight, one frame per step: ``{"cell": [x, y, z], "text": str,
            "slipped": bool}``; the page then animates it.

    Returns:
        The page.
    """
    name = title or f"apmdp: world {world.name}"
    data = {
        "title": name,
        "scene": scene_of(world).to_dict(),
        "cells": [list(map(int, c)) for c in (cells or [])],
        "actions": list(actions or []),
        "formula": formula,
        "command": command,
        "frames": [
            {
                "cell": list(map(int, f["cell"])),
                "text": str(f["text"]),
                "slipped": bool(f["slipped"]),
            }
            for f in (frames or [])
        ],
    }
    page = _TEMPLATE.replace("__DATA__", _json_for_script(data), 1)
    return page.replace("__TITLE__", html.escape(name), 1)


def save_html(world: Any, path: str | os.PathLike[str], **kwargs: Any) -> None:
    """Write the 3D viewer (see :func:`html_page`) to ``path`` atomically.

    Args:
        world: The world.
        path: The HTML file.
        **kwargs: Passed to :func:`html_page`.
    """
    atomic_write_text(path, html_page(world, **kwargs))
