"""How soon a fresh checkout's dashboard is usable, in Debian's chromium: server start ->
/_stcore/health, health -> the Train page interactive (its Start button visible and enabled),
and the first Start (the page's default settings) -> a reward curve drawn, then moving (redrawn
with more episodes). The clock for the last two starts at the click, which comes as soon as the
page is interactive (a user is slower, so this is the worst case for the kernel's compile).

    .venv/bin/python -m bench.startup [--rev REV ...] [--repeats N]

Each revision (default HEAD, i.e. what is committed) is cloned into a temporary directory, as a
user's fresh checkout (no numba cache, no bytecode), and started three ways:

- installed: after the install step README gives (``python -m rlinf.core.warmup`` builds numba's
  cache next to the source; its time is printed too);
- no install step: numba's cache is empty, the server compiles the kernel as it starts;
- restart: that same clone started again (with the cache its first start wrote).

Revisions are timed interleaved, one start of each in turn, so load elsewhere hits them alike;
with ``--repeats`` each round has clones of its own, and the medians (and ranges) end the output.
Targets (issue 26): Start -> moving curve <= 1.5 s on a fresh checkout; interactive < 3 s.
"""

from __future__ import annotations

import argparse
import os
import re
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from playwright.sync_api import sync_playwright

from harness.browser import CHROMIUM, CHROMIUM_ARGS, curves_js
from harness.server import ROOT, Server

POINTS_JS = curves_js("return curves.length ? curves[0].data[0].length : 0;")  # the return chart's points
INSTALL_STEP = [sys.executable, "-m", "rlinf.core.warmup"]
NO_CACHE_DIR = {"NUMBA_CACHE_DIR": ""}
"""numba's cache next to the source, as for a user (an empty value is numba's default)."""


def measure(browser, checkout: Path) -> tuple[float, float, float, float]:
    """Seconds to healthy, from healthy to interactive, from Start to the first curve, and from
    Start to that curve having moved (redrawn with more points), for the server of ``checkout``."""
    server = Server(Path(tempfile.mkdtemp()) / "runs.sqlite", env=NO_CACHE_DIR, app=checkout / "app.py")
    t0 = time.perf_counter()
    server.start()
    healthy = time.perf_counter()
    try:
        page = browser.new_page()
        page.goto(server.url)
        start = page.get_by_role("button", name=re.compile("Start"))
        start.wait_for(state="visible", timeout=60_000)
        while not start.is_enabled():
            time.sleep(0.02)
        interactive = time.perf_counter()
        start.click()
        page.wait_for_function(f"() => ({POINTS_JS})() > 0", timeout=120_000, polling=50)
        drawn = time.perf_counter()
        first = page.evaluate(POINTS_JS)
        page.wait_for_function(f"() => ({POINTS_JS})() > {first}", timeout=120_000, polling=50)
        moving = time.perf_counter()
        page.close()
    finally:
        server.stop()
    return healthy - t0, interactive - healthy, drawn - interactive, moving - interactive


def commit(rev: str) -> str | None:
    """The commit ``rev`` names in this repository, None if it names none (or looks like an option)."""
    if rev.startswith("-"):
        return None
    verify = ["git", "rev-parse", "--verify", "--quiet", f"{rev}^{{commit}}"]
    proc = subprocess.run(verify, cwd=ROOT, capture_output=True, text=True)
    return proc.stdout.strip() if proc.returncode == 0 else None


def clone(sha: str, into: Path) -> Path:
    """A fresh checkout of commit ``sha`` of this repository (its committed files only)."""
    subprocess.run(["git", "clone", "--quiet", "--shared", "--no-checkout", str(ROOT), str(into)], check=True)
    subprocess.run(["git", "checkout", "--quiet", "--detach", sha], cwd=into, check=True)
    return into


def install_step(checkout: Path) -> float:
    """Seconds README's install step takes in ``checkout`` (the kernel compiled into its cache)."""
    t0 = time.perf_counter()
    subprocess.run(INSTALL_STEP, cwd=checkout, env={**os.environ, **NO_CACHE_DIR}, check=True, capture_output=True)
    return time.perf_counter() - t0


def line(rev: str, how: str, figures: tuple[float, float, float, float]) -> str:
    up, ready, drawn, moving = figures
    met = "met" if moving <= 1.5 else "NOT met"
    return (
        f"{rev} {how}: Start -> moving curve {moving:.2f} s (target <= 1.5 s: {met}; drawn {drawn:.2f} s); "
        f"server healthy after {up:.2f} s, page interactive {ready:.2f} s later (target < 3 s); "
        f"load {os.getloadavg()[0]:.2f}"
    )


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(prog="python -m bench.startup", description=__doc__.split("\n\n")[0])
    parser.add_argument("--rev", action="append", help="a revision to clone and time (repeatable; default HEAD)")
    parser.add_argument("--repeats", type=int, default=1, help="rounds of fresh clones (1-10, default 1)")
    args = parser.parse_args(argv)
    if not 1 <= args.repeats <= 10:
        parser.error("--repeats must be 1-10")
    revs, moving = args.rev or ["HEAD"], {}
    shas = {rev: commit(rev) for rev in revs}
    if unknown := [rev for rev, sha in shas.items() if sha is None]:
        parser.error(f"not a commit of {ROOT}: {', '.join(unknown)}")
    with tempfile.TemporaryDirectory(prefix="rlinf-startup-") as tmp, sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
        for r in range(args.repeats):
            fresh = {rev: clone(shas[rev], Path(tmp) / f"{r}-{i}-cold") for i, rev in enumerate(revs)}
            installed = {rev: clone(shas[rev], Path(tmp) / f"{r}-{i}-installed") for i, rev in enumerate(revs)}
            for rev in revs:
                print(f"{rev} install step ({' '.join(INSTALL_STEP[1:])}): {install_step(installed[rev]):.2f} s")
            for how, checkouts in (("installed", installed), ("no install step", fresh), ("restart", fresh)):
                for rev in revs:
                    figures = measure(browser, checkouts[rev])
                    moving.setdefault((rev, how), []).append(figures[3])
                    print(line(rev, how, figures), flush=True)
        browser.close()
    if args.repeats > 1:
        for (rev, how), times in moving.items():
            print(
                f"{rev} {how}: Start -> moving curve median {statistics.median(times):.2f} s "
                f"({min(times):.2f}-{max(times):.2f} s over {len(times)} rounds)"
            )


if __name__ == "__main__":
    main(sys.argv[1:])
