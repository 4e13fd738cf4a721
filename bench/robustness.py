"""How long the Robustness page takes to answer with its defaults (β = 3, 10; 2 blocks of 6 seeds).

    .venv/bin/python -m bench.robustness

A whole-page AppTest in a fresh process: (a) the first press of Run the study (training, the
worlds' exact optima and the shown verdicts; the kernels' compilation included), (b) a rerun
showing the kept result, (c) the same settings pressed again (the study kept for every
session), (d) another perturbation kind (its verdicts tested on first view), and the load
average, since the machine's other work shows in every figure.
"""

from __future__ import annotations

import os
import tempfile
import time
from pathlib import Path

from streamlit.testing.v1 import AppTest

from harness.server import ROOT

os.environ.setdefault("RLINF_DB", str(Path(tempfile.mkdtemp()) / "bench.sqlite"))


def timed(at: AppTest, label: str) -> None:
    t0 = time.perf_counter()
    at.run()
    assert not at.exception and not at.error, [e.value for e in at.error]
    print(f"{label}: {time.perf_counter() - t0:.2f} s")


def main() -> None:
    at = AppTest.from_file(str(ROOT / "app.py"), default_timeout=600)
    at.run()
    at.switch_page("pages/robustness.py")
    at.run()
    at.button(key="robust-run").click()
    timed(at, "(a) first Run the study, fresh process")
    timed(at, "(b) rerun showing the kept result")
    at.button(key="robust-run").click()
    timed(at, "(c) Run again, same settings")
    at.radio(key="robust-kind").set_value("wind")
    timed(at, "(d) switch to the wind")
    print(f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")


if __name__ == "__main__":
    main()
