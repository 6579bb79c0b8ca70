"""A replay page: one self-contained HTML file (a canvas and a little JavaScript; no network,
no build step) that replays shots from their exact traces.

The page holds each shot's trace (the ball states right after every event) and evaluates the
same motion law as ``trajectory.position_at`` in JavaScript, so what it draws at time t is
where the simulator says the balls are at t, at any zoom and any frame rate. It shows the
table, the numbered balls, each ball's path so far, the shot's aiming line, and a timeline:
play/pause, the previous/next shot, a slider that scrubs within the shot, the speed, and the
list of shots with the referee's call on each (the words of the GIF replays, ``animation``).

The address selects a moment: ``game.html#t=4.2`` is 4.2 s into the whole replay (shots follow
one another, each held ``HOLD`` s at rest), ``game.html#shot=2&t=0.5`` is 0.5 s into shot 2
(shots count from 0, the break first). With a moment in the address the page opens paused
there; without one it plays from the start. ``scale=250`` (px per metre) fixes the zoom, which
otherwise fits the window. ``<output id="status">`` says what is drawn
(``data-state`` "ready" or "error: ...", ``data-shot``, ``data-t``) and how table metres map to
page pixels (``data-scale`` px per metre, ``data-x0``/``data-y0``: the page pixel of the
table point (0, l), the top-left corner of the cloth: pixel = (x0 + x s, y0 + (l - y) s)).
"""

from __future__ import annotations

import html
import json
from pathlib import Path

import numpy as np

from ninepool_ti.errors import NinepoolError
from ninepool_ti.game import rules
from ninepool_ti.game.rules import ball_on
from ninepool_ti.game.state import GameState, ShotRecord
from ninepool_ti.io.animation import (
    _aim_line,
    _trace_of,
    call_words,
    plan_words,
    player_name,
    pocket_words,
    shot_labels,
)
from ninepool_ti.io.render import BALL_COLOURS, CLOTH, CUSHION, DARK_NUMBER, RAIL
from ninepool_ti.physics.kernels import layout as L
from ninepool_ti.physics.params import DEFAULT
from ninepool_ti.physics.table import BALL_IDS, Table, make_table

HTML_SUFFIXES = (".html", ".htm")
HOLD = 1.0  # s a shot stays at rest on the timeline before the next one starts
MARGIN = 0.1  # m of rail drawn around the cloth
DECIMALS = 7  # decimals kept of the trace's numbers (SI units: 0.1 um, 0.1 um/s, ...)


def _css(bgr) -> str:
    b, g, r = (int(v) for v in bgr)
    return f"rgb({r},{g},{b})"


def _num(a) -> list:
    """Nested lists of floats rounded to ``DECIMALS`` places (a compact page)."""
    return np.round(np.asarray(a, dtype=np.float64), DECIMALS).tolist()


def _shot(i: int, rec, label: str, table: Table, names) -> dict:
    res, tr = _trace_of(rec, i)
    k = int(tr.length[0])
    if k < 1:
        raise NinepoolError("a shot to replay has an empty trace")
    if bool(np.asarray(tr.overflow)[0]):
        raise NinepoolError(f"{label}: the trace overflowed; simulate with a longer trace_len")
    st = tr.states[0, :k]
    before = rec.before
    if label == "break":
        head = "break"
    else:
        on = int(ball_on(np.asarray(before.on_table, bool)))
        head = f"{label}: {player_name(rec, names)}" + (f", ball on {on}" if on > 0 else "")
    call, colour = call_words(rec, names)
    aim, aim_colour = _aim_line(rec, table)
    pots = [(b, pocket_words(b, p), t) for b, p, t in res.pocketed(0)]
    return {
        "label": label,
        "head": head,
        "plan": plan_words(rec),
        "call": call,
        "callColour": _css(colour),
        "pots": [[int(b), w, round(float(t), 4)] for b, w, t in pots],
        "on": [bool(v) for v in np.asarray(before.on_table, bool)],
        "times": _num(tr.times[0, :k]),
        # Per event and ball: x, y, vx, vy, wx, wy (what the motion law needs) and the state.
        "xy": _num(st[:, :, 0:2]),
        "v": _num(st[:, :, 2:4]),
        "w": _num(st[:, :, 4:6]),
        "state": np.round(st[:, :, 7]).astype(int).tolist(),
        "aim": None if aim is None else _num(aim),
        "aimColour": None if aim is None else _css(aim_colour),
    }


def _table_of(res) -> Table:
    return getattr(res, "table", None) or make_table("9ft")


def _table(table: Table) -> dict:
    return {
        "w": table.w,
        "l": table.l,
        "cushion": table.cushion_width,
        "margin": MARGIN,
        "headString": table.head_string,
        "footSpot": _num(table.foot_spot),
        "pockets": _num(table.pockets),
        "jaws": _num(table.jaws),
        "noses": _num(table.linear),
        "colours": {"cloth": _css(CLOTH), "rail": _css(RAIL), "cushion": _css(CUSHION)},
    }


def replay_data(records, table: Table | None = None, names=None, title="", labels=None) -> dict:
    """The page's data: the table, the ball set, and per shot its words and its trace.
    ``labels``: a name per shot (default "break", "shot 1", ... as ``ninepool play`` counts)."""
    if len(records) == 0:
        raise NinepoolError("no shots to replay")
    table = table or _table_of(records[0].results)
    params = getattr(records[0].results, "params", None) or DEFAULT
    b = params.ball
    labels = list(labels) if labels is not None else shot_labels(records)
    return {
        "title": title,
        "table": _table(table),
        "ball": {"R": b.R, "us": b.u_s, "ur": b.u_r, "g": b.g},
        "states": {"sliding": L.SLIDING, "rolling": L.ROLLING, "pocketed": L.POCKETED},
        "balls": [
            {"id": BALL_IDS[k], "colour": _css(BALL_COLOURS[k]), "dark": k in DARK_NUMBER}
            for k in range(L.NB)
        ],
        "hold": HOLD,
        "shots": [
            _shot(i, rec, lab, table, names) for i, (rec, lab) in enumerate(zip(records, labels))
        ],
    }


def replay_page(records, table: Table | None = None, names=None, title="", labels=None) -> str:
    """The HTML text of a replay of ``records`` (``game.ShotRecord``s played with trace)."""
    data = replay_data(records, table, names, title, labels)
    blob = json.dumps(data, separators=(",", ":")).replace("</", "<\\/")
    return (
        PAGE.replace("__TITLE__", html.escape(title or "ninepool replay"))
        .replace("__STYLE__", STYLE)
        .replace("__DATA__", blob)
        .replace("__SCRIPT__", SCRIPT)
    )


def write_replay(records, path, table: Table | None = None, names=None, title="", labels=None):
    """Write the replay page of ``records`` to ``path`` (.html); returns the path."""
    path = Path(path)
    if path.suffix.lower() not in HTML_SUFFIXES:
        raise NinepoolError(f"a replay page must end in .html, not {str(path)!r}")
    text = replay_page(records, table, names, title, labels)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text, encoding="utf-8")
    except OSError as e:
        raise NinepoolError(f"could not write {str(path)!r}: {e.strerror}") from None
    return path


def write_shot_page(balls, on_table, results, path, shot_id: str = "shot", title: str = ""):
    """The replay page of shot 0 of ``results`` (simulated with trace from ``balls`` [1, 10, 2]
    and ``on_table`` [1, 10]), judged as an ordinary shot when an object ball was on."""
    on = np.asarray(on_table, bool)
    before = GameState(np.asarray(balls[0], float), on[0].copy(), is_break=False)
    verdict = rules.judge_batch(results, on[:1])[0] if on[0, 1:].any() else None
    reward = rules.reward(verdict) if verdict is not None else None
    action = None if results.actions is None else results.actions[0]
    rec = ShotRecord(before, action, verdict, reward, results)
    return write_replay([rec], path, results.table, title=title, labels=[shot_id])


PAGE = """<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8">
<title>__TITLE__</title>
<style>__STYLE__</style></head>
<body>
<canvas id="table"></canvas>
<div id="panel">
  <h1 id="title"></h1>
  <div id="head"></div><div id="plan"></div><div id="call"></div>
  <div id="controls">
    <button id="prev" title="previous shot (left arrow)">&#9664;&#9664;</button>
    <button id="play" title="play / pause (space)">play</button>
    <button id="next" title="next shot (right arrow)">&#9654;&#9654;</button>
    <select id="speed" title="speed"><option value="0.25">0.25x</option>
      <option value="0.5">0.5x</option><option value="1" selected>1x</option>
      <option value="2">2x</option></select>
  </div>
  <input id="scrub" type="range" min="0" max="1" step="0.001" value="0"
         title="time within the shot">
  <div id="clock"></div>
  <ol id="shots" start="0"></ol>
  <output id="status" data-state="loading"></output>
</div>
<script id="replay-data" type="application/json">__DATA__</script>
<script>__SCRIPT__</script>
</body></html>
"""

STYLE = """
html, body { margin: 0; padding: 0; background: #202020; color: #e6e6e6;
  font: 14px/1.4 system-ui, sans-serif; }
body { display: flex; align-items: flex-start; }
canvas { display: block; flex: none; }
#panel { padding: 10px 14px; max-width: 460px; }
h1 { font-size: 16px; margin: 0 0 8px; }
#plan { color: #c8c8c8; } #call { min-height: 1.4em; }
#controls { margin: 10px 0 4px; } button, select { font: inherit; margin-right: 4px; }
#scrub { width: 100%; } #clock { color: #aaa; margin-bottom: 8px; }
#shots { padding-left: 22px; margin: 0; } #shots li { cursor: pointer; padding: 1px 0; }
#shots li.now { background: #3a3a3a; }
#status { display: none; }
"""

SCRIPT = r"""
"use strict";
const D = JSON.parse(document.getElementById("replay-data").textContent);
const T = D.table, B = D.ball, S = D.states, shots = D.shots;
const status = document.getElementById("status");
window.addEventListener("error", (e) => { status.dataset.state = "error: " + e.message; });
const cv = document.getElementById("table"), ctx = cv.getContext("2d");
const $ = (id) => document.getElementById(id);
let scale = 1, cur = 0, tNow = 0, G = 0, playing = false, last = null;
// Timeline: shot k runs from start[k] for its duration, then rests HOLD s.
const dur = shots.map((s) => s.times[s.times.length - 1]);
const start = [];
dur.reduce((acc, d, k) => { start[k] = acc; return acc + d + D.hold; }, 0);
const total = start[shots.length - 1] + dur[shots.length - 1];

let fixedScale = null;  // px per metre asked for in the address (else: fit the window)
function layout() {
  const wm = T.w + 2 * T.margin, lm = T.l + 2 * T.margin;
  scale = fixedScale ||
    Math.max(80, Math.min((window.innerHeight - 4) / lm, (window.innerWidth - 300) / wm));
  const dpr = window.devicePixelRatio || 1;
  cv.style.width = Math.round(wm * scale) + "px";
  cv.style.height = Math.round(lm * scale) + "px";
  cv.width = Math.round(wm * scale * dpr);
  cv.height = Math.round(lm * scale * dpr);
  ctx.setTransform(dpr, 0, 0, dpr, 0, 0);
}
const px = (x) => (x + T.margin) * scale;
const py = (y) => (T.l + T.margin - y) * scale;

// The motion law of physics/trajectory.py (position_at): a ball after dt s of its state.
function position(k, b, s, dt) {
  const [x, y] = s.xy[k][b], [vx, vy] = s.v[k][b], [wx, wy] = s.w[k][b], st = s.state[k][b];
  if (st === S.sliding) {
    const ux = vx - B.R * wy, uy = vy + B.R * wx, un = Math.hypot(ux, uy);
    if (un === 0) return [x + vx * dt, y + vy * dt];
    const hx = ux / un, hy = uy / un, ts = 2 * un / (7 * B.us * B.g), t = Math.min(dt, ts);
    const a = 0.5 * B.us * B.g * t * t, rest = Math.max(dt - ts, 0);
    const sx = vx - B.us * B.g * ts * hx, sy = vy - B.us * B.g * ts * hy;
    return [x + vx * t - a * hx + rest * sx, y + vy * t - a * hy + rest * sy];
  }
  if (st === S.rolling) {
    const vn = Math.hypot(vx, vy);
    if (vn === 0) return [x, y];
    const t = Math.min(dt, vn / (B.ur * B.g)), a = 0.5 * B.ur * B.g * t * t / vn;
    return [x + vx * t - a * vx, y + vy * t - a * vy];
  }
  return [x, y];
}
function segment(s, t) {  // the last event at or before t
  let k = 0;
  while (k + 1 < s.times.length && s.times[k + 1] <= t) k++;
  return k;
}
function balls(s, t) {  // [[x, y] or null (not on the table)] at time t of shot s
  const k = segment(s, t);
  return s.on.map((on, b) => (on && s.state[k][b] !== S.pocketed
    ? position(k, b, s, t - s.times[k]) : null));
}
const paths = shots.map((s, i) => {  // each ball's path, sampled every 10 ms and at events
  const ts = [];
  for (let t = 0; t < dur[i]; t += 0.01) ts.push(t);
  s.times.forEach((t) => ts.push(t));
  ts.sort((a, b) => a - b);
  return { ts: ts, at: ts.map((t) => balls(s, t)) };
});

function drawTable() {
  ctx.fillStyle = T.colours.rail; ctx.fillRect(0, 0, cv.width, cv.height);
  const c = T.cushion;
  ctx.fillStyle = T.colours.cushion;
  ctx.fillRect(px(-c), py(T.l + c), (T.w + 2 * c) * scale, (T.l + 2 * c) * scale);
  ctx.fillStyle = T.colours.cloth;
  ctx.fillRect(px(0), py(T.l), T.w * scale, T.l * scale);
  const disc = (x, y, r, fill) => {
    ctx.beginPath(); ctx.arc(px(x), py(y), r * scale, 0, 2 * Math.PI);
    ctx.fillStyle = fill; ctx.fill();
  };
  T.pockets.forEach(([x, y, r]) => disc(x, y, r, "rgb(15,15,15)"));
  T.jaws.forEach(([x, y, r]) => disc(x, y, r, T.colours.cushion));
  ctx.strokeStyle = "rgb(60,190,140)"; ctx.lineWidth = 1;
  T.noses.forEach(([x1, y1, x2, y2]) => {
    ctx.beginPath(); ctx.moveTo(px(x1), py(y1)); ctx.lineTo(px(x2), py(y2)); ctx.stroke();
  });
  ctx.strokeStyle = "rgb(60,150,120)";
  ctx.beginPath(); ctx.moveTo(px(0), py(T.headString)); ctx.lineTo(px(T.w), py(T.headString));
  ctx.stroke();
  disc(T.footSpot[0], T.footSpot[1], 2 / scale, "rgb(200,220,200)");
}
function drawBall(b, x, y) {
  const r = B.R * scale, cx = px(x), cy = py(y), info = D.balls[b];
  ctx.beginPath(); ctx.arc(cx, cy, r, 0, 2 * Math.PI);
  ctx.fillStyle = info.colour; ctx.fill();
  if (b === 9) {
    ctx.beginPath(); ctx.arc(cx, cy, 0.7 * r, 0, 2 * Math.PI);
    ctx.fillStyle = "rgb(245,245,245)"; ctx.fill();
  }
  ctx.strokeStyle = "rgb(10,10,10)"; ctx.lineWidth = 1;
  ctx.beginPath(); ctx.arc(cx, cy, r, 0, 2 * Math.PI); ctx.stroke();
  if (b > 0) {
    ctx.fillStyle = info.dark ? "rgb(255,255,255)" : "rgb(0,0,0)";
    ctx.font = "bold " + Math.round(1.1 * r) + "px sans-serif";
    ctx.textAlign = "center"; ctx.textBaseline = "middle";
    ctx.fillText(info.id, cx, cy + 0.05 * r);
  }
}
function draw() {
  const s = shots[cur], t = tNow;
  drawTable();
  if (s.aim) {
    ctx.save(); ctx.setLineDash([6, 6]); ctx.strokeStyle = s.aimColour;
    ctx.globalAlpha = 0.6; ctx.lineWidth = 1; ctx.beginPath();
    s.aim.forEach(([x, y], i) => (i ? ctx.lineTo(px(x), py(y)) : ctx.moveTo(px(x), py(y))));
    ctx.stroke(); ctx.restore();
  }
  const p = paths[cur], now = balls(s, t);
  ctx.save(); ctx.globalAlpha = 0.55; ctx.lineWidth = 1.5;
  for (let b = 0; b < now.length; b++) {
    ctx.strokeStyle = b === 8 ? "rgb(110,110,110)" : D.balls[b].colour;
    ctx.beginPath();
    let open = false;
    for (let i = 0; i < p.ts.length && p.ts[i] <= t; i++) {
      const q = p.at[i][b];
      if (!q) { open = false; continue; }
      if (open) ctx.lineTo(px(q[0]), py(q[1])); else ctx.moveTo(px(q[0]), py(q[1]));
      open = true;
    }
    if (open && now[b]) ctx.lineTo(px(now[b][0]), py(now[b][1]));
    ctx.stroke();
  }
  ctx.restore();
  now.forEach((q, b) => { if (q) drawBall(b, q[0], q[1]); });
  const atRest = t >= dur[cur];
  $("head").textContent = s.head;
  $("plan").textContent = s.plan;
  if (atRest) {
    $("call").textContent = s.call; $("call").style.color = s.callColour;
  } else {
    const sofar = s.pots.filter((q) => q[2] <= t).map((q) => q[1]);
    $("call").textContent = sofar.join(", "); $("call").style.color = "";
  }
  $("scrub").max = dur[cur]; $("scrub").value = t;
  $("clock").textContent = "shot " + cur + " of " + (shots.length - 1) + "   t = " +
    t.toFixed(2) + " s of " + dur[cur].toFixed(2) + " s   (replay " +
    (start[cur] + t).toFixed(2) + " s of " + total.toFixed(2) + " s)";
  document.querySelectorAll("#shots li").forEach((li, k) => li.classList.toggle("now", k === cur));
  const r = cv.getBoundingClientRect();
  Object.assign(status.dataset, { shot: cur, t: t, scale: scale,
    x0: r.left + window.scrollX + px(0), y0: r.top + window.scrollY + py(T.l) });
  if (!status.dataset.state.startsWith("error")) status.dataset.state = "ready";
}
function seekGlobal(g) {  // G: a time on the whole replay's timeline
  G = Math.max(0, Math.min(g, total));
  let k = 0;
  while (k + 1 < shots.length && start[k + 1] <= G) k++;
  cur = k; tNow = Math.min(G - start[k], dur[k]);  // the rest after a shot shows its end
}
function seek(k, t) {
  k = Math.max(0, Math.min(k, shots.length - 1));
  seekGlobal(start[k] + Math.max(0, Math.min(t, dur[k])));
}
function setPlaying(on) {
  playing = on; last = null; $("play").textContent = on ? "pause" : "play";
  if (on) requestAnimationFrame(tick);
}
function tick(ms) {
  if (!playing) return;
  if (last !== null) seekGlobal(G + (ms - last) / 1000 * Number($("speed").value));
  last = ms; draw();
  if (G >= total) setPlaying(false); else requestAnimationFrame(tick);
}
function fromHash() {
  const q = new URLSearchParams(location.hash.replace(/^#/, ""));
  const zoom = Number(q.get("scale"));
  fixedScale = zoom > 0 ? zoom : null;
  layout();
  if (!q.has("t") && !q.has("shot")) return false;
  const t = Number(q.get("t") || 0);
  if (q.has("shot")) seek(Number(q.get("shot")), t); else seekGlobal(t);
  return true;
}
function init() {
  $("title").textContent = D.title || "ninepool replay";
  const list = $("shots");
  shots.forEach((s, k) => {
    const li = document.createElement("li");
    li.textContent = s.label + ": " + s.call;
    li.style.color = s.callColour;
    li.addEventListener("click", () => { setPlaying(false); seek(k, 0); draw(); });
    list.appendChild(li);
  });
  $("play").addEventListener("click", () => {
    if (!playing && G >= total) seek(0, 0);
    setPlaying(!playing);
  });
  $("prev").addEventListener("click", () => { seek(tNow > 0.05 ? cur : cur - 1, 0); draw(); });
  $("next").addEventListener("click", () => { seek(cur + 1, 0); draw(); });
  $("scrub").addEventListener("input", (e) => {
    setPlaying(false); seek(cur, Number(e.target.value)); draw();
  });
  window.addEventListener("keydown", (e) => {
    if (e.key === " ") { e.preventDefault(); $("play").click(); }
    else if (e.key === "ArrowLeft") $("prev").click();
    else if (e.key === "ArrowRight") $("next").click();
  });
  window.addEventListener("hashchange", () => { if (fromHash()) { setPlaying(false); draw(); } });
  window.addEventListener("resize", () => { layout(); draw(); });
  const paused = fromHash();
  draw();
  if (!paused) setPlaying(true);
}
init();
"""
