"""The floor under bench/chromium.py's figure: what chromium's main thread spends on a live
refresh that rlinf cannot make cheaper by drawing less (issue 11's 50 ms target).

    .venv/bin/python -m bench.chromium_floor [--seconds 15] [--reps 40] [--rounds 3] [--widgets 60]

(a) Streamlit's own refresh: a minimal app (one progress bar in an ``st.fragment(run_every=1)``,
    its text changing each second; with ``--widgets N`` number inputs outside the fragment too)
    served by ``streamlit run`` on a free 127.0.0.1 port; CDP TaskDuration per refresh over
    ``--seconds``. Nothing of rlinf's is on that page, so it is what any Streamlit fragment
    refresh costs here.
(b) One ``Plotly.react`` of a learning curve like the Train page's (two runs: a mean line and a
    95 % band each, 300 points, a horizontal legend) in a static page served from 127.0.0.1,
    with the installed plotly package's plotly.js: the median call and the TaskDuration per
    redraw over ``--reps`` redraws, as drawn, and with what could be switched off (mode bar,
    hover, fixed axis ranges); then three charts as one figure of three panels.

No assertion: it prints figures. The Train page draws three curves per refresh (return, length,
entropy) on top of (a), so (a) + 3 x (b) is what the page's design costs at best.
"""

from __future__ import annotations

import argparse
import functools
import http.server
import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import plotly
from playwright.sync_api import sync_playwright

from bench._harness import CHROMIUM, CHROMIUM_ARGS
from harness.server import free_port

MINIMAL_APP = """
import os, time
import streamlit as st
for i in range(int(os.environ.get("FLOOR_WIDGETS", "0"))):
    st.number_input(f"field {i}", key=f"w{i}")
@st.fragment(run_every=1.0)
def live():
    t = int(time.time())
    st.progress((t % 100) / 100, text=f"running · episode {t}")
live()
"""

CURVE_PAGE = """<!doctype html><html><head><script src="plotly.min.js"></script></head><body>
<div id="g" style="width:1300px;height:420px"></div><script>
function runs(t, axes) {  // two runs: band (toself) + mean line, 300 points each
  const out = [];
  for (let r = 0; r < 2; r++) {
    const x = [], y = [], lo = [], hi = [];
    for (let i = 0; i < 300; i++) {
      const e = (i + t) * 10, v = -100 + 90 * (1 - Math.exp(-e / 3000)) + 10 * r + Math.sin(e / 50);
      x.push(e); y.push(v); lo.push(v - 5); hi.push(v + 5);
    }
    out.push({type: 'scatter', x: x.concat(x.slice().reverse()), y: hi.concat(lo.slice().reverse()),
              fill: 'toself', line: {width: 0}, showlegend: false, hoverinfo: 'skip', ...axes});
    out.push({type: 'scatter', mode: 'lines', x, y, name: 'run ' + r, ...axes});
  }
  return out;
}
const BASE = {title: {text: 'Return per episode'}, xaxis: {title: {text: 'episode'}},
              yaxis: {title: {text: 'return'}}, legend: {orientation: 'h', y: -0.25}, uirevision: 'live'};
const PANELS = {uirevision: 'live', xaxis: {domain: [0, 1], anchor: 'y'}, yaxis: {domain: [0.55, 1]},
  xaxis2: {domain: [0, 0.47], anchor: 'y2'}, yaxis2: {domain: [0, 0.4], anchor: 'x2'},
  xaxis3: {domain: [0.53, 1], anchor: 'y3'}, yaxis3: {domain: [0, 0.4], anchor: 'x3'}};
const three = t => [['x', 'y'], ['x2', 'y2'], ['x3', 'y3']].flatMap(([xa, ya]) => runs(t, {xaxis: xa, yaxis: ya}));
window.redraws = async (reps, extra, config, panels) => {
  const g = document.getElementById('g');
  g.style.height = panels ? '760px' : '420px';
  Plotly.purge(g);
  const layout = panels ? PANELS : {...BASE, ...extra}, data = t => panels ? three(t) : runs(t, {});
  await Plotly.newPlot(g, data(0), layout, config);
  const times = [];
  for (let k = 1; k <= reps; k++) {
    const d = data(k), t0 = performance.now();
    await Plotly.react(g, d, layout, config);
    times.push(performance.now() - t0);
    await new Promise(r => setTimeout(r, 20));
  }
  times.sort((a, b) => a - b);
  return times[Math.floor(times.length / 2)];
};
</script></body></html>"""

VARIANTS = [  # name, layout on top of the page's, plotly config, three panels
    ("as drawn (one chart)", {}, {}, False),
    ("no mode bar", {}, {"displayModeBar": False}, False),
    ("hover off", {"hovermode": False}, {}, False),
    ("fixed axis ranges", {"xaxis": {"range": [0, 6000]}, "yaxis": {"range": [-110, 10]}}, {}, False),
    ("static plot (no interaction)", {}, {"staticPlot": True}, False),
    ("three panels in one figure", {}, {}, True),
]


def task_ms(cdp) -> float:
    return 1000 * {m["name"]: m["value"] for m in cdp.send("Performance.getMetrics")["metrics"]}["TaskDuration"]


def streamlit_floor(browser, widgets: int, seconds: float, rounds: int) -> float:
    """TaskDuration per refresh of the minimal fragment app."""
    work = Path(tempfile.mkdtemp(prefix="rlinf-floor-"))
    (work / "app.py").write_text(MINIMAL_APP)
    port = free_port()
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "streamlit",
            "run",
            str(work / "app.py"),
            "--server.headless",
            "true",
            "--server.address",
            "127.0.0.1",
            "--server.port",
            str(port),
            "--browser.gatherUsageStats",
            "false",
        ],
        cwd=work,
        env={**os.environ, "FLOOR_WIDGETS": str(widgets)},
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        page = browser.new_page(viewport={"width": 1400, "height": 1000})
        deadline = time.monotonic() + 60
        while True:
            try:
                page.goto(f"http://127.0.0.1:{port}/")
                break
            except Exception:
                if time.monotonic() > deadline:
                    raise
                time.sleep(0.5)
        page.get_by_text("running · episode").wait_for(timeout=60_000)
        time.sleep(3)  # past the first runs
        cdp = page.context.new_cdp_session(page)
        cdp.send("Performance.enable")
        progress = page.get_by_text("running · episode")
        per_refresh = []
        for _ in range(rounds):
            t0, first = task_ms(cdp), progress.inner_text()
            time.sleep(seconds / rounds)
            t1, last = task_ms(cdp), progress.inner_text()
            refreshes = int(last.rsplit(" ", 1)[1]) - int(first.rsplit(" ", 1)[1])  # the text holds the time in s
            per_refresh.append((t1 - t0) / max(1, refreshes))
        page.close()
        return statistics.median(per_refresh)
    finally:
        proc.terminate()
        proc.wait(timeout=30)
        shutil.rmtree(work, ignore_errors=True)


def plotly_floor(browser, reps: int, rounds: int) -> list[tuple[str, float, float]]:
    """(variant, median Plotly.react call ms, TaskDuration ms per redraw) of the curve page."""
    work = Path(tempfile.mkdtemp(prefix="rlinf-floor-"))
    (work / "index.html").write_text(CURVE_PAGE)
    shutil.copyfile(Path(plotly.__file__).parent / "package_data" / "plotly.min.js", work / "plotly.min.js")

    class Quiet(http.server.SimpleHTTPRequestHandler):
        def log_message(self, *args) -> None:
            pass

    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), functools.partial(Quiet, directory=str(work)))
    threading.Thread(target=server.serve_forever, daemon=True).start()
    try:
        page = browser.new_page(viewport={"width": 1400, "height": 1000})
        page.goto(f"http://127.0.0.1:{server.server_port}/index.html")
        cdp = page.context.new_cdp_session(page)
        cdp.send("Performance.enable")
        calls: dict[str, list[float]] = {name: [] for name, *_ in VARIANTS}
        tasks: dict[str, list[float]] = {name: [] for name, *_ in VARIANTS}
        for _ in range(rounds):  # interleaved rounds: other work on the machine hits every variant alike
            for name, extra, config, panels in VARIANTS:
                spec = f"{json.dumps(extra)}, {json.dumps(config)}, {json.dumps(panels)}"
                page.evaluate(f"redraws(5, {spec})")  # warm
                t0 = task_ms(cdp)
                calls[name].append(page.evaluate(f"redraws({reps}, {spec})"))
                tasks[name].append((task_ms(cdp) - t0) / (reps + 1))  # + the newPlot
        page.close()
        return [(name, statistics.median(calls[name]), statistics.median(tasks[name])) for name, *_ in VARIANTS]
    finally:
        server.shutdown()
        shutil.rmtree(work, ignore_errors=True)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seconds", type=float, default=15, help="seconds of refreshes measured (3-120)")
    ap.add_argument("--reps", type=int, default=40, help="redraws per Plotly variant (5-500)")
    ap.add_argument("--rounds", type=int, default=3, help="interleaved rounds, the median is printed (1-20)")
    ap.add_argument("--widgets", type=int, default=60, help="number inputs outside the fragment, second run (0-500)")
    args = ap.parse_args()
    if (
        not 3 <= args.seconds <= 120
        or not 5 <= args.reps <= 500
        or not 0 <= args.widgets <= 500
        or not 1 <= args.rounds <= 20
    ):
        ap.error("--seconds must be 3-120, --reps 5-500, --widgets 0-500 and --rounds 1-20")
    print(
        f"chromium floor {time.strftime('%Y-%m-%d %H:%M')}: {os.cpu_count()} cores, "
        f"load average {os.getloadavg()[0]:.2f}"
    )
    with sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
        try:
            base = streamlit_floor(browser, 0, args.seconds, args.rounds)
            wide = streamlit_floor(browser, args.widgets, args.seconds, args.rounds)
            print(
                f"(a) Streamlit fragment refresh, one progress bar: {base:.1f} ms of main thread per refresh; "
                f"with {args.widgets} number inputs outside the fragment: {wide:.1f} ms"
            )
            rows = plotly_floor(browser, args.reps, args.rounds)
        finally:
            browser.close()
    print(f"(b) Plotly.react of one learning curve, {args.reps} redraws (plotly.js {plotly.__version__} package)")
    print(f"    {'variant':32s} {'median call':>12s} {'main thread/redraw':>19s}")
    for name, median, per in rows:
        print(f"    {name:32s} {median:9.1f} ms {per:16.1f} ms")
    one = rows[0][2]
    print(
        f"floor of the Train page's design: (a) + 3 x (b) = {base:.0f} + 3 x {one:.0f} = {base + 3 * one:.0f} ms "
        f"per refresh (target 50); one three-panel figure instead: {base + rows[-1][2]:.0f} ms"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
