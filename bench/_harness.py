"""Shared parts of the load test and the soak (the server itself is harness.server's): Debian's
chromium through Playwright, /proc samplers for the server's memory and threads, a /_stcore/health
poller, and the Train page driven like a user.

Each Playwright browser context is its own Streamlit session. An init script records, inside
every page, when the displayed episode counters and the return chart change and any error
element that appears, so measuring costs the page nothing but a MutationObserver.
"""

from __future__ import annotations

import re
import subprocess
import sys
import threading
import time
import urllib.request
from dataclasses import dataclass, field
from pathlib import Path
from urllib.parse import parse_qs, urlencode, urlparse

from playwright.sync_api import Browser, BrowserContext, Page

from harness.browser import CHROMIUM, CHROMIUM_ARGS  # noqa: F401  (re-exported to the load test and soak)
from ui.identity import COOKIE

RECORDER_JS = r"""
(() => {
  if (window !== window.top) return;  // the top page watches its frames itself
  const R = window.__rl = {counter: null, counters: [], points: null, chart: [], errors: [], seen: {}};
  const observed = new WeakSet();
  const now = () => performance.timeOrigin + performance.now();
  function scan() {
    // the run lines are drawn by the live view's frame (ui.live_feed), which updates them itself:
    // its document gets an observer of its own
    const frame = document.querySelector('.st-key-curves iframe');  // ui.live_figures
    const doc = frame && frame.contentDocument;
    if (doc && doc.documentElement && !observed.has(doc)) {
      observed.add(doc);
      new MutationObserver(scan).observe(doc.documentElement, {subtree: true, childList: true, characterData: true});
    }
    let s = '';
    for (const p of (doc ? doc.querySelectorAll('.run-progress') : [])) s += p.textContent + '|';
    // one refresh may reach the DOM in a few commits (one per run line): changes closer than
    // 150 ms are the same refresh, timestamped when its last part landed
    const merge = (list, value) => {
      const t = now(), last = list[list.length - 1];
      if (last && t - last[0] < 150) { last[0] = t; last[1] = value; } else list.push([t, value]);
    };
    if (s !== R.counter) { R.counter = s; merge(R.counters, s); }
    // the return chart's last plotted episode, per trace: changes when the chart shows new data
    const el = doc && doc.querySelector('.uplot');  // the return chart (canvas, uPlot)
    const u = el && el._uplot, x = u && u.data[0];
    const pts = x && x.length ? String(x[x.length - 1]) : '';
    if (pts && pts !== R.points) { R.points = pts; merge(R.chart, pts); }
    const bad = document.querySelectorAll(
      '[data-testid="stException"], [data-testid="stAlertContentError"], [data-testid="stConnectionStatus"]');
    for (const e of bad) {
      const text = (e.getAttribute('data-testid') + ': ' + e.textContent).slice(0, 300);
      if (!R.seen[text]) { R.seen[text] = 1; R.errors.push([now(), text]); }
    }
    for (const e of document.querySelectorAll('[data-testid="stAlertContentWarning"]')) {
      const text = e.textContent;
      if (/not saved|not being saved/.test(text) && !R.seen[text]) {
        R.seen[text] = 1; R.errors.push([now(), 'warning: ' + text.slice(0, 300)]);
      }
    }
  }
  const start = () => new MutationObserver(scan).observe(document.documentElement,
      {subtree: true, childList: true, characterData: true});
  if (document.readyState === 'loading') document.addEventListener('DOMContentLoaded', start); else start();
})();
"""

PROGRESS_JS = """() => {  // the live view's run lines (ui.live_feed), drawn in its frame
  const frame = document.querySelector('.st-key-curves iframe');
  const doc = frame && frame.contentDocument;
  return doc ? [...doc.querySelectorAll('.run-progress')].map(e => e.textContent) : [];
}"""
EPISODE_RE = re.compile(r"(running|paused|done|stopped|error) · episode (\d+)/(\d+)")


def pct(values: list[float], q: float) -> float:
    """The q-th percentile (0-100) with linear interpolation; nan when empty."""
    if not values:
        return float("nan")
    s = sorted(values)
    k = (len(s) - 1) * q / 100
    lo = int(k)
    hi = min(lo + 1, len(s) - 1)
    return s[lo] + (s[hi] - s[lo]) * (k - lo)


# -- /proc ---------------------------------------------------------------------------------
def _status(pid: int) -> dict[str, str]:
    out = {}
    with open(f"/proc/{pid}/status") as f:
        for line in f:
            key, _, value = line.partition(":")
            out[key] = value.strip()
    return out


def descendants(pid: int) -> list[int]:
    """pid and all its children, grandchildren, ... (from /proc/<pid>/task/*/children)."""
    found, todo = [], [pid]
    while todo:
        p = todo.pop()
        found.append(p)
        try:
            for task in Path(f"/proc/{p}/task").iterdir():
                todo += [int(c) for c in (task / "children").read_text().split()]
        except OSError:
            pass
    return found


def rss_mb(pid: int) -> float:
    """VmRSS of pid and its descendants, in MB."""
    total = 0
    for p in descendants(pid):
        try:
            total += int(_status(p).get("VmRSS", "0 kB").split()[0])
        except OSError:
            pass
    return total / 1024


def threads(pid: int) -> int:
    return int(_status(pid)["Threads"])


def cpu_seconds(pid: int) -> float:
    """utime + stime of pid (its own threads), in seconds."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / 100  # USER_HZ is 100 on Linux


def thread_names(pid: int) -> list[str] | None:
    """Python thread names of pid via ``py-spy dump`` (Python 3.11 does not name OS threads, so
    /proc cannot tell them apart); None when py-spy is not installed (it is optional)."""
    spy = Path(sys.executable).with_name("py-spy")
    if not spy.exists():
        return None
    out = subprocess.run([str(spy), "dump", "-p", str(pid)], capture_output=True, text=True, timeout=60).stdout
    return [line.split('"')[1] for line in out.splitlines() if line.startswith("Thread ") and '"' in line]


def tree_cpu_seconds(pid: int, exclude: int | None = None) -> float:
    """CPU seconds of pid and its live descendants, leaving out ``exclude``'s subtree."""
    skip = set(descendants(exclude)) if exclude else set()
    total = 0.0
    for p in descendants(pid):
        if p not in skip:
            try:
                total += cpu_seconds(p)
            except OSError:
                pass
    return total


def machine_busy() -> tuple[float, float]:
    """(busy, total) jiffies of all cores since boot, from /proc/stat."""
    parts = [int(x) for x in Path("/proc/stat").read_text().split("\n", 1)[0].split()[1:]]
    idle = parts[3] + parts[4]
    return sum(parts) - idle, sum(parts)


class ProcSampler(threading.Thread):
    """Samples (t, RSS MB, threads) of a server process every ``every`` seconds."""

    def __init__(self, pid: int, every: float) -> None:
        super().__init__(name="bench-proc", daemon=True)
        self.pid, self.every = pid, every
        self.samples: list[tuple[float, float, int]] = []
        self._halt = threading.Event()

    def sample(self) -> tuple[float, float, int]:
        s = (time.monotonic(), rss_mb(self.pid), threads(self.pid))
        self.samples.append(s)
        return s

    def run(self) -> None:
        while not self._halt.is_set():
            try:
                self.sample()
            except OSError:
                return
            self._halt.wait(self.every)

    def halt(self) -> None:
        self._halt.set()
        if self.is_alive():
            self.join(5)


class HealthPoller(threading.Thread):
    """GETs /_stcore/health every ``every`` seconds; records latency and failures."""

    def __init__(self, url: str, every: float = 0.5, timeout: float = 5.0) -> None:
        super().__init__(name="bench-health", daemon=True)
        self.url, self.every, self.timeout = f"{url}/_stcore/health", every, timeout
        self.latencies: list[float] = []
        self.failures: list[str] = []
        self._halt = threading.Event()

    def run(self) -> None:
        while not self._halt.is_set():
            t0 = time.perf_counter()
            try:
                with urllib.request.urlopen(self.url, timeout=self.timeout) as r:
                    r.read()
                    if r.status != 200:
                        self.failures.append(f"HTTP {r.status}")
            except OSError as exc:
                self.failures.append(f"{type(exc).__name__}: {exc}")
            self.latencies.append(time.perf_counter() - t0)
            self._halt.wait(self.every)

    def halt(self) -> None:
        self._halt.set()
        if self.is_alive():
            self.join(10)


# -- the Train page, driven like a user ----------------------------------------------------
def fill(page, label: str, value: int) -> None:
    """Type ``value`` into the form's number field ``label`` and wait until the page shows it."""
    box = page.get_by_label(label, exact=True)
    if box.input_value() != str(value):
        box.fill(str(value))
        box.press("Enter")
        page.wait_for_function(
            "([l, v]) => [...document.querySelectorAll('input')]"
            ".some(i => i.getAttribute('aria-label') === l && i.value === v)",
            arg=[label, str(value)],
        )


@dataclass
class Session:
    """One browser context (= one Streamlit session) on the Train page."""

    context: BrowserContext
    page: Page
    run_ids: list[str] = field(default_factory=list)
    browser_id: str | None = None
    """The identity in this tab's cookie (ui.identity): a tab opened with it is the same browser."""
    shown: dict[str, int] = field(default_factory=dict)
    """Episodes each run's line showed once it was stopped."""

    @classmethod
    def open(
        cls,
        browser: Browser,
        url: str,
        run_ids: list[str] = (),
        browser_id: str | None = None,
        timeout_ms: int = 60_000,
    ) -> Session:
        """A new tab on the Train page; with ``run_ids``, the URL a reload or a bookmark would use,
        and with ``browser_id``, in the browser that has that identity (its runs are its own)."""
        context = browser.new_context(viewport={"width": 1400, "height": 1800})
        if browser_id is not None:
            context.add_cookies(
                [{"name": COOKIE, "value": browser_id, "url": url, "httpOnly": True, "sameSite": "Strict"}]
            )
        context.add_init_script(RECORDER_JS)
        page = context.new_page()
        page.set_default_timeout(timeout_ms)
        query = [("run", r) for r in run_ids]
        page.goto(url + ("/?" + urlencode(query) if query else ""))
        page.get_by_text("New runs").wait_for()
        return cls(context, page, list(run_ids))

    def prepare(self, *, seeds: int, episodes: int, throttled: bool = True) -> None:
        """Fill the form at the top; Q-learning and soft Q (β = 1) are the page's default pair.
        Throttled: 20 episodes/s (one step left of the default 50 on the speed slider); else max."""
        pg = self.page
        for label, value in (("Seeds", seeds), ("Episodes", episodes)):
            fill(pg, label, value)
        pg.get_by_role("slider").first.press("ArrowLeft" if throttled else "End")  # the form's speed
        pg.get_by_text(f"Speed {'20' if throttled else 'max'} episodes/s").wait_for()

    def press_start(self) -> None:
        self._before = self.url_run_ids()
        self.page.get_by_role("button", name="Start").click()

    def wait_started(self, runs: int = 2, timeout: float = 60) -> list[str]:
        """Wait until ?run= lists ``runs`` new ids; returns them (fewer on timeout)."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if len([i for i in self.url_run_ids() if i not in self._before]) >= runs:
                break
            self.page.wait_for_timeout(200)
        new = [i for i in self.url_run_ids() if i not in self._before]
        self.run_ids += [i for i in new if i not in self.run_ids]
        self.browser_id = next((c["value"] for c in self.context.cookies() if c["name"] == COOKIE), None)
        return new

    def start(self, *, seeds: int, episodes: int, throttled: bool = True) -> list[str]:
        """Fill the sidebar, press Start, wait until the two runs show; their run ids."""
        self.prepare(seeds=seeds, episodes=episodes, throttled=throttled)
        self.press_start()
        return self.wait_started()

    def url_run_ids(self) -> list[str]:
        return parse_qs(urlparse(self.page.url).query).get("run", [])

    def counters(self) -> list[tuple[str, int, int]]:
        """(status, episodes done, episodes planned) of every run line shown."""
        texts = self.page.evaluate(PROGRESS_JS)
        return [(m[1], int(m[2]), int(m[3])) for t in texts if (m := EPISODE_RE.search(t))]

    def click_first(self, key_prefix: str) -> bool:
        """Click the first enabled button whose key starts with ``key_prefix`` (the run controls
        are icons: ``stop-<id>``, ``remove-<id>``) from inside the page (no actionability waits:
        a page busy drawing answers slowly, and each click reruns the page anyway)."""
        return self.page.evaluate(
            """p => { const b = [...document.querySelectorAll(`[class*="st-key-${p}"] button`)].find(b => !b.disabled);
                      if (b) b.click(); return !!b; }""",
            key_prefix,
        )

    def stop_runs(self, timeout: float = 60) -> bool:
        """Press Stop on every running run; True when none is running or paused any more."""

        def settled() -> bool:
            return not any(st in ("running", "paused") for st, _, _ in self.counters())

        return self._click_until("stop-", settled, timeout)

    def remove_runs(self, timeout: float = 60) -> bool:
        """Press Remove on every run line; True when none is left."""
        return self._click_until("remove-", lambda: not self.counters(), timeout)

    def _click_until(self, key_prefix: str, until, timeout: float) -> bool:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if until():
                return True
            self.click_first(key_prefix)
            self.page.wait_for_timeout(700)
        return until()

    def record(self) -> dict:
        return self.page.evaluate(
            "() => window.__rl ? {counters: __rl.counters, chart: __rl.chart, errors: __rl.errors} : null"
        )

    def close(self) -> None:
        self.context.close()


def change_gaps(events: list[list], t_from: float, t_to: float) -> list[float]:
    """Seconds between consecutive recorded changes that both fall inside [t_from, t_to] (ms)."""
    ts = [t for t, _ in events if t_from <= t <= t_to]
    return [(b - a) / 1000 for a, b in zip(ts, ts[1:])]


def check_store(db: Path, run_ids: list[str], shown: dict[str, int] | None = None) -> tuple[dict[str, int], list[str]]:
    """Every run started must be in the store with its rows: counts by final status, and problems
    (missing run, status error/running, rows != seeds x episodes_done, episodes shown != stored)."""
    from rlinf.store.runstore import RunStore

    statuses: dict[str, int] = {}
    problems = []
    with RunStore(db) as store:
        for run_id in run_ids:
            try:
                rec = store.get_run(run_id)
            except KeyError:
                problems.append(f"lost: {run_id} is not in the store")
                continue
            statuses[rec.status] = statuses.get(rec.status, 0) + 1
            if rec.status in ("error", "running", "paused", "interrupted"):
                problems.append(f"{run_id}: final status {rec.status} {rec.error or ''}".strip())
            rows = len(store.episodes([run_id])["seed"])
            if rows != rec.config["seeds"] * rec.episodes_done:
                problems.append(
                    f"{run_id}: {rows} rows stored for {rec.config['seeds']} seeds x {rec.episodes_done} episodes"
                )
            if shown and run_id in shown and shown[run_id] != rec.episodes_done:
                problems.append(f"{run_id}: page shows {shown[run_id]} episodes, store has {rec.episodes_done}")
    return statuses, problems


def server_log_errors(log: Path) -> list[str]:
    """One line per traceback (its last line) or error line the server printed. Tracebacks that
    end in starlette's WebSocketDisconnected are left out: Streamlit logs them when a client
    hangs up mid-message, which the websocket clients do when they close."""
    text = log.read_text(errors="replace") if log.exists() else ""
    found: list[str] = []
    for line in text.splitlines():
        if re.match(r"[\w.]+(Error|Exception|Exit|Disconnected)\b.*:|[\w.]+(Error|Exception)$", line):
            if "WebSocketDisconnected" not in line:
                found.append(line)  # the last line of a traceback: what was raised
        elif re.search(r"\bERROR\b|\bCRITICAL\b", line):
            found.append(line)  # a logged error without a traceback
    return found
