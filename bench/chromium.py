"""What one live refresh of the Train page costs chromium's main thread, and whether its charts are
updated in place or re-created (issue 11: <= 50 ms of main-thread time per refresh, 0 charts
re-created per refresh).

    .venv/bin/python -m bench.chromium [--duration 20] [--seeds N] [--warmup 5] [--trace 5] [--app PATH]

Starts its own `streamlit run app.py` on a free 127.0.0.1 port (run store in a temp dir; --app
serves another copy, e.g. an older commit's, for comparison) and one Debian chromium page at
1400 x 1000. The form keeps its defaults (Q-learning and soft Q at β = 1, the default seeds and
speed) but Episodes = 100,000, so both runs train through the whole window. After Start, once a
curve is drawn and the episode counters move, and ``--warmup`` seconds more, it measures for
``--duration`` seconds:

- main-thread time, CDP ``Performance.getMetrics`` at the start and end of the window and every
  second. TaskDuration is the wall time the renderer's main thread spent inside tasks, every
  task (script, style, layout, paint, GC, message decoding, DevTools commands) of every frame it
  runs: this page and its same-origin iframes. It is busy time, not CPU time: a task descheduled
  on a loaded machine still counts, so ThreadTime (the main thread's CPU time) is printed beside
  it. How that was checked, and is re-checked on every run: a busy loop of known length run as a
  page task adds that length to TaskDuration and ScriptDuration ("calibration", on the idle page
  before Start), and ``--trace`` seconds of a Chrome trace after the window give the same total
  as the renderer main thread's top-level tasks (ThreadControllerImpl::RunTask on CrRendererMain,
  their wall and thread durations over the same interval: getMetrics' Timestamp and the trace
  share a clock) within a few per cent ("trace check", with where that time went). Script,
  Layout and RecalcStyle are parts of TaskDuration and "other" is the rest; ScriptDuration counts
  less JS than the trace does (the trace's JS own time was about twice it on the st.plotly_chart page),
  so JS is part of "other" too. DevToolsCommandDuration (the metric reads) and the chart
  observer's JS time are this benchmark's own share and are printed.
- refreshes: changes of the run lines' "episode n/N" progress text, drawn by the live view's
  frame from the live feed (the harness's recorder, a MutationObserver on the page and on the
  frame's document; parts of one refresh closer than 150 ms count once). Main-thread ms per
  refresh = ΔTaskDuration / refreshes: it charges everything the page did in the window (the
  pictures' slower refresh and the run table's reruns too) to the live refreshes.
- chart nodes: every chart root, plotly's (``.js-plotly-plot``: the pictures) and the canvas
  curves' (``.uplot``), in the document and in every same-origin iframe's document (walked at
  every DOM change in any of them) is tagged once, in a WeakMap; a node not seen before is a new
  (re-created) chart. Each chart's drawn data (points, each trace's last x and y and a checksum
  of its z, from the ``_fullData`` plotly.js keeps on the node, or the columns the uPlot instance
  holds) is read at the start and end of the window: "updated, not re-created" is the same node
  with moved data. The curves must move; grid pictures whose values have converged may not.
- long tasks (PerformanceObserver 'longtask', > 50 ms) in the window: count and longest.

Ends with PASS/FAIL against the targets. The load average is printed: on 2 cores the server's
training and any other work share the CPU with chromium, which inflates busy time.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import sys
import tempfile
import threading
import time
from datetime import datetime
from pathlib import Path

from playwright.sync_api import sync_playwright

from bench._harness import CHROMIUM, CHROMIUM_ARGS, RECORDER_JS, Session, fill, pct
from harness.server import ROOT, Server

TARGET_MS = 50.0
EPISODES = 100_000

CHARTS_JS = r"""
(() => {
  if (window !== window.top) return;  // the top page walks the iframes itself
  const C = window.__charts = {ids: new WeakMap(), next: 0, born: [], latest: {}, longtasks: [], self: 0};
  const now = () => performance.timeOrigin + performance.now();
  const watched = new WeakSet();  // documents with an observer, iframes with a load listener
  function stKey(el) {  // the Streamlit key (st-key-*) of the element holding el
    for (let e = el; e; e = e.parentElement) {
      for (const c of e.classList || []) if (c.startsWith('st-key-')) return c.slice(7);
    }
    return '?';
  }
  function docs() {  // [document, label]: the page and every same-origin iframe's document, nested ones too
    const out = [[document, '']];
    for (let i = 0; i < out.length; i++) {
      for (const f of out[i][0].querySelectorAll('iframe')) {
        if (!watched.has(f)) { watched.add(f); f.addEventListener('load', scan); }
        let d = null;
        try { d = f.contentDocument; } catch (e) { d = null; }  // cross-origin: not ours to read
        if (d && !out.some(o => o[0] === d)) out.push([d, out[i][1] + 'iframe ' + stKey(f) + ' ']);
      }
    }
    return out;
  }
  function charts() {  // [node, label]: in an iframe, labelled by the frame's key and the chart's place in it
    const found = [];
    for (const [d, frame] of docs()) {
      [...d.querySelectorAll('.js-plotly-plot, .uplot')].forEach((el, i) => {
        const name = el.dataset && el.dataset.name && el.dataset.name !== 'undefined' ? el.dataset.name : '';
        found.push([el, frame ? `${frame}#${i}${name ? ' ' + name : ''}` : stKey(el)]);
      });
    }
    return found;
  }
  function scan() {
    const t0 = performance.now();
    for (const [d] of docs()) {
      if (!watched.has(d)) {
        watched.add(d);
        new MutationObserver(scan).observe(d, {subtree: true, childList: true});
      }
    }
    for (const [el, key] of charts()) {
      if (!C.ids.has(el)) { C.ids.set(el, ++C.next); C.born.push([now(), key]); }
      const seen = describe(el, key);  // the last drawn data of each key, through a remount's gap
      if (seen.traces) C.latest[key] = seen;
    }
    C.self += performance.now() - t0;
  }
  const last = a => (a && a.length) ? String(a[a.length - 1]) : '';
  const total = z => {  // a checksum of a heatmap's z (pictures keep x and y and change z)
    let sum = 0;
    for (const row of z || []) for (const v of (row && row.length !== undefined ? row : [row])) sum += +v || 0;
    return z ? sum.toPrecision(12) : '';
  };
  function describe(el, key) {
    // what plotly.js drew (data as given, as a fallback), or a canvas chart's (uPlot) columns:
    // its shared x, then each series' y
    const u = el._uplot;
    const traces = u ? u.data.slice(1).map(y => ({x: u.data[0], y})) : (el._fullData || el.data || []);
    return {id: C.ids.get(el) || 0, key, traces: traces.length, iframe: key.startsWith('iframe'),
            points: traces.reduce((n, t) => n + ((t.x && t.x.length) || 0), 0),
            ends: traces.map(t => last(t.x) + ':' + last(t.y) + ':' + total(t.z)).join(' ')};
  }
  C.state = () => charts().map(([el, key]) => describe(el, key));
  C.snapshot = () => ({now: C.state(), latest: Object.values(C.latest)});
  try {
    new PerformanceObserver(list => {
      for (const e of list.getEntries()) C.longtasks.push([performance.timeOrigin + e.startTime, e.duration]);
    }).observe({type: 'longtask', buffered: true});
  } catch (e) { C.longtasks = null; }
  if (document.readyState === 'loading') document.addEventListener('DOMContentLoaded', scan); else scan();
})();
"""

BUSY_JS = """ms => new Promise(done => setTimeout(() => {
  const t = performance.now(); while (performance.now() - t < ms); done(); }, 0))"""


def parse() -> argparse.Namespace:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--duration", type=float, default=20, help="seconds measured (5-600)")
    ap.add_argument("--seeds", type=int, default=None, help="seeds per run (default: the page's)")
    ap.add_argument("--warmup", type=float, default=5, help="seconds of live refreshes before measuring")
    ap.add_argument("--trace", type=float, default=5, help="seconds of Chrome trace to check TaskDuration (0: skip)")
    ap.add_argument("--app", type=Path, default=ROOT / "app.py", help="another copy of app.py to serve (experiments)")
    args = ap.parse_args()
    if not 5 <= args.duration <= 600 or not 0 <= args.warmup <= 600 or not 0 <= args.trace <= 30:
        ap.error("--duration must be 5-600 s, --warmup 0-600 s and --trace 0-30 s")
    if args.seeds is not None and not 1 <= args.seeds <= 1000:
        ap.error("--seeds must be 1-1000")
    return args


class Metrics:
    """Performance.getMetrics of one page, in ms (Timestamp in s, as CDP gives it)."""

    def __init__(self, page) -> None:
        self.cdp = page.context.new_cdp_session(page)
        self.cdp.send("Performance.enable")

    def read(self) -> dict[str, float]:
        raw = {m["name"]: m["value"] for m in self.cdp.send("Performance.getMetrics")["metrics"]}
        out = {k: v * 1000 for k, v in raw.items() if k.endswith("Duration") or k == "ThreadTime"}
        out["Timestamp"] = raw["Timestamp"]
        return out


def delta(a: dict[str, float], b: dict[str, float]) -> dict[str, float]:
    return {k: b[k] - a[k] for k in a}


def settle(metrics: Metrics, quiet_ms: float = 5, every: float = 0.5, timeout: float = 20) -> float:
    """Wait until the page's main thread is idle (under ``quiet_ms`` of tasks in ``every`` s);
    the last interval's task ms."""
    deadline, last = time.monotonic() + timeout, metrics.read()
    while time.monotonic() < deadline:
        time.sleep(every)
        now = metrics.read()
        busy, last = now["TaskDuration"] - last["TaskDuration"], now
        if busy < quiet_ms:
            return busy
    return busy


def calibrate(page, metrics: Metrics, ms: float = 200) -> str:
    """A busy loop of ``ms`` run as a page task, seen through getMetrics on the idle page."""
    idle = settle(metrics)
    a = metrics.read()
    page.evaluate(BUSY_JS, ms)
    d = delta(a, metrics.read())
    return (
        f"calibration (idle page, {idle:.1f} ms of tasks in the 0.5 s before): a {ms:g} ms busy loop in a page task "
        f"added TaskDuration {d['TaskDuration']:.1f} ms, ScriptDuration {d['ScriptDuration']:.1f} ms, "
        f"ThreadTime (CPU) {d['ThreadTime']:.1f} ms"
    )


def self_times(events: list[dict]) -> dict[str, float]:
    """ms of each event name's own time (its duration less its children's) on one thread."""
    out: dict[str, float] = {}
    stack: list[list] = []  # [end, name, children's ms]
    for e in sorted(events, key=lambda e: (e["ts"], -e.get("dur", 0))):
        while stack and stack[-1][0] <= e["ts"]:
            end, name, kids = stack.pop()
            out[name] = out.get(name, 0.0) + kids
        dur = e.get("dur", 0) / 1000
        if stack:
            stack[-1][2] -= dur
        stack.append([e["ts"] + e.get("dur", 0), e["name"], dur])
    for _, name, own in stack:
        out[name] = out.get(name, 0.0) + own
    return out


def trace_check(browser, page, metrics: Metrics, seconds: float) -> list[str]:
    """ΔTaskDuration and ΔThreadTime over ``seconds`` against the renderer main thread's top-level
    tasks (wall and thread durations) in a Chrome trace of the same interval (getMetrics'
    Timestamp and the trace's ts share a clock), and where that thread's time went."""
    browser.start_tracing(page=page, categories=["toplevel", "devtools.timeline", "v8"])
    try:
        a = metrics.read()
        time.sleep(seconds)
        b = metrics.read()
    finally:
        raw = browser.stop_tracing()
    data = json.loads(raw)
    events = data["traceEvents"] if isinstance(data, dict) else data
    mains = {
        (e["pid"], e["tid"])
        for e in events
        if e.get("ph") == "M" and e.get("name") == "thread_name" and e["args"].get("name") == "CrRendererMain"
    }
    t0, t1 = a["Timestamp"] * 1e6, b["Timestamp"] * 1e6
    wall: dict[tuple[int, int], float] = {}
    cpu: dict[tuple[int, int], float] = {}
    for e in events:
        thread = (e.get("pid"), e.get("tid"))
        if e.get("ph") == "X" and e.get("name") == "ThreadControllerImpl::RunTask" and thread in mains:
            lo, hi = max(e["ts"], t0), min(e["ts"] + e.get("dur", 0), t1)
            if hi > lo:
                wall[thread] = wall.get(thread, 0.0) + (hi - lo) / 1000
                cpu[thread] = cpu.get(thread, 0.0) + e.get("tdur", 0) / 1000 * (hi - lo) / max(e.get("dur", 1), 1)
    if not wall:
        return ["trace check: no renderer main-thread tasks found in the trace"]
    ours = max(wall, key=wall.get)  # the page's renderer; a spare renderer idles
    d = delta(a, b)
    span = b["Timestamp"] - a["Timestamp"]
    inside = [
        e for e in events if e.get("ph") == "X" and (e["pid"], e["tid"]) == ours and t0 <= e["ts"] and e["ts"] < t1
    ]
    top = sorted(self_times(inside).items(), key=lambda kv: -kv[1])[:8]
    js: dict[str, float] = {}  # outermost JS calls by the script that defines the called function
    outer_end = 0.0
    for e in sorted((e for e in inside if e["name"] == "FunctionCall"), key=lambda e: e["ts"]):
        if e["ts"] >= outer_end:
            url = e.get("args", {}).get("data", {}).get("url") or "?"
            name = url.split("?")[0].rstrip("/").rsplit("/", 1)[-1] or url
            js[name] = js.get(name, 0.0) + e.get("dur", 0) / 1000
            outer_end = e["ts"] + e.get("dur", 0)
    by_script = sorted(js.items(), key=lambda kv: -kv[1])[:5]
    return [
        f"trace check over {span:.2f} s: ΔTaskDuration {d['TaskDuration']:.1f} ms vs {wall[ours]:.1f} ms of top-level "
        f"tasks (RunTask) on CrRendererMain ({(d['TaskDuration'] - wall[ours]) / wall[ours] * 100:+.1f} %); "
        f"ΔThreadTime {d['ThreadTime']:.1f} ms vs their thread time {cpu[ours]:.1f} ms",
        f"  main thread in the trace, own ms per second (ΔScriptDuration {d['ScriptDuration'] / span:.0f}/s): "
        + ", ".join(f"{name} {ms / span:.0f}" for name, ms in top if ms / span >= 0.5),
        "  JS entered through FunctionCall (with what it calls), by script, ms per second: "
        + ", ".join(f"{name} {ms / span:.0f}" for name, ms in by_script),
    ]


def by_key(snapshot: dict) -> dict[str, dict]:
    """The newest chart node of each key (a key shows one chart): on the page now, else the last
    one drawn (a re-created chart may be between nodes); what is on the page now wins a tie."""
    out: dict[str, dict] = {}
    for c in snapshot["latest"] + snapshot["now"]:
        if c["key"] not in out or c["id"] >= out[c["key"]]["id"]:
            out[c["key"]] = c
    return out


def wait_live(session: Session, timeout: float = 90) -> None:
    """Until the return curve has points and the run lines' episode counters have moved."""
    page = session.page
    page.wait_for_function(
        "() => window.__charts && __charts.state().some(c => c.key.includes('curve') && c.points > 0)",
        timeout=timeout * 1000,
    )
    first = session.counters()
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        time.sleep(0.5)
        now = session.counters()
        if now and first and [n for _, n, _ in now] != [n for _, n, _ in first]:
            return
    raise TimeoutError(f"the episode counters did not move in {timeout:g} s: {session.counters()}")


DRAWS_JS = """() => Object.fromEntries([...document.querySelectorAll('iframe')].flatMap(f => {
    const key = [...(f.closest('[class*="st-key-"]') || f).classList].find(c => c.startsWith('st-key-')) || '?';
    try { return f.contentWindow.rlinfDraws ? [[key.slice(7), f.contentWindow.rlinfDraws]] : []; }
    catch (e) { return []; } }))"""
"""Each live-figures frame's own count and time of draws (ui/live_figures_assets/live_figures.js)."""


def measure(session: Session, metrics: Metrics, duration: float) -> dict:
    """The window: metrics every second, chart state and page records at both ends."""
    page = session.page
    draws0 = page.evaluate(DRAWS_JS)
    state0 = page.evaluate("() => __charts.snapshot()")
    self0 = page.evaluate("() => __charts.self")
    t_start = time.time() * 1000
    samples = [(t_start, metrics.read())]
    end = time.monotonic() + duration
    while (left := end - time.monotonic()) > 0:
        time.sleep(min(1.0, left))
        samples.append((time.time() * 1000, metrics.read()))
    t_end = samples[-1][0]
    state1 = page.evaluate("() => __charts.snapshot()")
    draws1 = page.evaluate(DRAWS_JS)
    page_side = page.evaluate("() => ({born: __charts.born, longtasks: __charts.longtasks, self: __charts.self})")
    return dict(
        t=(t_start, t_end),
        samples=samples,
        state=(state0, state1),
        rec=session.record(),
        draws={
            k: (
                v["count"] - draws0.get(k, {"count": 0})["count"],
                v["totalMs"] - draws0.get(k, {"totalMs": 0})["totalMs"],
            )
            for k, v in draws1.items()
        },
        observer_ms=page_side["self"] - self0,
        born=[b for b in page_side["born"] if t_start <= b[0] <= t_end],
        longtasks=None
        if page_side["longtasks"] is None
        else [lt for lt in page_side["longtasks"] if t_start <= lt[0] <= t_end],
    )


def report(m: dict, duration: float, checked: list[str]) -> bool:
    t0, t1 = m["t"]
    secs = (t1 - t0) / 1000
    d = delta(m["samples"][0][1], m["samples"][-1][1])
    refreshes = [t for t, _ in m["rec"]["counters"] if t0 <= t <= t1]
    n = len(refreshes)
    per = {k: (d[k] / n if n else float("nan")) for k in d}
    other = per["TaskDuration"] - per["ScriptDuration"] - per["LayoutDuration"] - per["RecalcStyleDuration"]
    print(f"  window {secs:.1f} s: {n} refreshes ({n / secs:.2f}/s)")
    print(f"  {'main thread':<34} {'per refresh':>12} {'per second':>11}  ms")
    for name, key in (
        ("TaskDuration (busy, all tasks)", "TaskDuration"),
        ("  ScriptDuration", "ScriptDuration"),
        ("  LayoutDuration", "LayoutDuration"),
        ("  RecalcStyleDuration", "RecalcStyleDuration"),
    ):
        print(f"  {name:<34} {per[key]:>12.1f} {d[key] / secs:>11.1f}")
    print(f"  {'  other (paint, parse, GC, ...)':<34} {other:>12.1f} {other * n / secs:>11.1f}")
    print(f"  {'ThreadTime (main-thread CPU)':<34} {per['ThreadTime']:>12.1f} {d['ThreadTime'] / secs:>11.1f}")
    print(
        f"  {'  of which the benchmark':<34} {(d['DevToolsCommandDuration'] + m['observer_ms']) / max(n, 1):>12.1f} "
        f"{(d['DevToolsCommandDuration'] + m['observer_ms']) / secs:>11.1f}"
        f"  (DevTools commands {d['DevToolsCommandDuration']:.1f} ms, chart observer {m['observer_ms']:.1f} ms)"
    )
    # the per-second series
    task_s, refresh_s = [], []
    for (a_t, a), (b_t, b) in zip(m["samples"], m["samples"][1:]):
        span = (b_t - a_t) / 1000
        if span > 0.5:
            task_s.append((b["TaskDuration"] - a["TaskDuration"]) / span)
            refresh_s.append(sum(1 for t in refreshes if a_t < t <= b_t) / span)
    print(f"  per second ({len(task_s)} samples)        {'p50':>7} {'p95':>7} {'max':>7}")
    print(f"  {'main-thread ms/s':<34} {pct(task_s, 50):>7.0f} {pct(task_s, 95):>7.0f} {max(task_s, default=0):>7.0f}")
    print(
        f"  {'refreshes/s':<34} {pct(refresh_s, 50):>7.2f} {pct(refresh_s, 95):>7.2f} {max(refresh_s, default=0):>7.2f}"
    )
    gaps = [(b - a) / 1000 for a, b in zip(refreshes, refreshes[1:])]
    if gaps:
        print(f"  {'seconds between refreshes':<34} {pct(gaps, 50):>7.2f} {pct(gaps, 95):>7.2f} {max(gaps):>7.2f}")
    # the charts
    before, after = by_key(m["state"][0]), by_key(m["state"][1])
    born: dict[str, int] = {}
    for _, key in m["born"]:
        born[key] = born.get(key, 0) + 1
    now = m["state"][1]["now"]
    print(f"  chart nodes at the end: {len(now)} ({sum(c['iframe'] for c in now)} in same-origin iframes)")
    print(
        f"  {'chart':<34} {'new nodes':>9} {'/refresh':>8}  {'same node':>9}  {'data moved':>10}  points start -> end"
    )
    moved_all = True
    for k in sorted(set(before) | set(after) | set(born)):
        a, b = before.get(k), after.get(k)
        same = "yes" if a and b and a["id"] == b["id"] else "no"
        moved = bool(a and b and (a["points"], a["ends"]) != (b["points"], b["ends"]))
        if "curve" in k:
            moved_all &= moved
        span = f"{a['points'] if a else '-'} -> {b['points'] if b else '-'}"
        row = f"{born.get(k, 0):>9} {born.get(k, 0) / max(n, 1):>8.2f}  {same:>9}  {'yes' if moved else 'no':>10}"
        print(f"  {k[:34]:<34} {row}  {span}")
    print("  (the curves' data must move; a grid picture's moves only while its values still change)")
    for k, (count, total) in sorted(m["draws"].items()):
        mean = total / count if count else float("nan")
        how = "canvas charts and run lines" if k == "curves" else "Plotly.react"
        print(f"  {'draws of ' + k:<34} {count:>9} in the window, {mean:.1f} ms each ({how}, in the frame)")
    new = len(m["born"])
    lt = m["longtasks"]
    if lt is None:
        print("  long tasks: PerformanceObserver 'longtask' not supported")
    else:
        longest = max((x[1] for x in lt), default=0)
        print(f"  long tasks (> 50 ms): {len(lt)} in the window, longest {longest:.0f} ms")
    if m["rec"]["errors"]:
        print("  page errors: " + "; ".join(e[1] for e in m["rec"]["errors"][:5]))
    ms = per["TaskDuration"]
    per_refresh = new / n if n else float("nan")
    for line in checked:
        print("  " + line)
    share = d["ThreadTime"] / d["TaskDuration"] if d["TaskDuration"] else float("nan")
    print(f"  {'load average at the end (1 min)':<34} {os.getloadavg()[0]:.2f}")
    print(f"  {'main thread on a CPU':<34} {share * 100:.0f} % of its busy time (ThreadTime / TaskDuration)")
    if share < 0.8:
        print(
            f"  note: the main thread waited for a CPU in {100 - share * 100:.0f} % of its busy time (the cores are "
            "shared with this server's training and page runs, chromium's other threads and any other work); "
            f"its CPU time is {per['ThreadTime']:.0f} ms per refresh"
        )
    problems = []
    if n == 0:
        problems.append("no refresh reached the page")
    if not ms <= TARGET_MS:
        problems.append(f"{ms:.1f} ms of main thread per refresh (target <= {TARGET_MS:g})")
    if new:
        problems.append(f"{per_refresh:.2f} chart nodes re-created per refresh (target 0)")
    if not moved_all:
        problems.append("a curve's drawn data did not move in the window")
    verdict = "PASS" if not problems else "FAIL"
    detail = "; ".join(problems) if problems else f"{ms:.1f} ms per refresh, 0 charts re-created, data moved"
    print(f"{verdict}: {detail} ({n} refreshes in {duration:g} s)")
    return not problems


def main() -> int:
    args = parse()
    tmp = Path(tempfile.mkdtemp(prefix="rlinf-chromium-"))
    print(
        f"chromium {datetime.now():%Y-%m-%d %H:%M}: the Train page's live refresh, default form, "
        f"{EPISODES} episodes, {args.warmup:g} s warm-up, {args.duration:g} s measured"
        + ("" if args.app.resolve() == (ROOT / "app.py").resolve() else f" ({args.app})")
        + "; "
        f"{os.cpu_count()} cores, load average {os.getloadavg()[0]:.2f} at start",
        flush=True,
    )
    server = Server(tmp / "runs.sqlite", app=args.app).start()
    budget = args.warmup + args.duration + args.trace + 300

    def give_up() -> None:
        print(f"FAIL: no result in {budget:.0f} s", flush=True)
        server.stop()
        os._exit(3)  # Playwright's driver closes the browser when this process goes

    watchdog = threading.Timer(budget, give_up)
    watchdog.daemon = True
    watchdog.start()
    try:
        with sync_playwright() as pw:
            browser = pw.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS, timeout=60_000)
            try:
                context = browser.new_context(viewport={"width": 1400, "height": 1000})
                context.add_init_script(RECORDER_JS)
                context.add_init_script(CHARTS_JS)
                page = context.new_page()
                page.set_default_timeout(60_000)
                page.goto(server.url)
                page.get_by_text("New runs").wait_for()
                session = Session(context, page)
                metrics = Metrics(page)
                print("  " + calibrate(page, metrics), flush=True)
                if args.seeds is not None:
                    fill(page, "Seeds", args.seeds)
                fill(page, "Episodes", EPISODES)
                speed = page.get_by_text("episodes/s: move the slider").first.text_content().split(":")[0]
                seeds = page.get_by_label("Seeds", exact=True).input_value()
                session.press_start()
                ids = session.wait_started(2)
                if len(ids) != 2:
                    print(f"FAIL: Start made {len(ids)} runs, not 2")
                    return 1
                wait_live(session)
                print(f"  runs {', '.join(ids)}: {seeds} seeds each, {speed}; live", flush=True)
                time.sleep(args.warmup)
                result = measure(session, metrics, args.duration)
                checked = trace_check(browser, page, metrics, args.trace) if args.trace else []
                ok = report(result, args.duration, checked)
                session.stop_runs(timeout=30)
            finally:
                browser.close()
    finally:
        server.stop()
        watchdog.cancel()
        shutil.rmtree(tmp, ignore_errors=True)
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
