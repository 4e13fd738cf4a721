"""Server time of one dashboard refresh with 4 runs x 10 seeds x 1000 episodes.

    .venv/bin/python -m bench.refresh

(a) the fragment's own work, timed directly: snapshot every run, build the three learning
    curves and the grid pictures of three runs (V + arrows + greedy path, the default kind), and
    serialise every figure to JSON as st.plotly_chart
    does; (b) a whole-page AppTest run of the Train page for context (it also builds the
    expanders below the live fragment, which a polling tick does not re-run).
"""

from __future__ import annotations

import os
import statistics
import tempfile
import time
from pathlib import Path

from harness.server import ROOT

os.environ.setdefault("RLINF_DB", str(Path(tempfile.mkdtemp()) / "bench.sqlite"))

from rlinf.core.config import TrainConfig
from rlinf.live import RunManager
from rlinf.viz import figures

CONFIGS = [
    TrainConfig(algo="q", seeds=10),
    TrainConfig(algo="soft", beta=1.0, seeds=10),
    TrainConfig(algo="soft", beta=10.0, seeds=10),
    TrainConfig(algo="expected_sarsa", seeds=10),
]


def fragment_work(lives) -> float:
    t0 = time.perf_counter()
    snaps = [r.snapshot() for r in lives]
    sources = [(s.label, s.history) for s in snaps]
    figs = [figures.curves_figure(sources, figures.CurveOptions(metric=m)) for m in ("return", "length", "entropy")]
    pics = [
        figures.agent_picture(s.mdp, s.q.mean(0), s.visits.sum(0), soft=s.config.uses_beta, beta=s.hyper.beta)
        for s in snaps[:3]
    ]
    vr, qr = figures.shared_range(pics, "v"), figures.shared_range(pics, "q")
    figs += [figures.value_figure(s.mdp, p, title=s.label, zrange=vr) for s, p in zip(snaps[:3], pics)]
    del qr  # the page draws one picture kind at a time; V + arrows + path is the costliest
    for f in figs:
        f.to_json()
    return time.perf_counter() - t0


def main() -> None:
    mgr = RunManager(max_active=8)
    lives = [mgr.start(c) for c in CONFIGS]
    for live in lives:
        live.join()
    assert all(r.snapshot().episodes_done == 1000 for r in lives)
    fragment_work(lives)
    times = [fragment_work(lives) for _ in range(10)]
    print(
        f"refresh (fragment work), 4 runs x 10 seeds x 1000 episodes: median {statistics.median(times) * 1e3:.0f} ms, "
        f"max {max(times) * 1e3:.0f} ms  (target < 200 ms)"
    )

    from streamlit.testing.v1 import AppTest

    from ui import state

    at = AppTest.from_file(str(ROOT / "app.py"), default_timeout=60)
    at.run()
    shared = state.manager()
    ids = [shared.start(c).run_id for c in CONFIGS]
    for i in ids:
        shared.get(i).join()
    at.query_params["run"] = ids
    at.run()
    page = []
    for _ in range(5):
        t0 = time.perf_counter()
        at.run()
        page.append(time.perf_counter() - t0)
    assert not at.exception, at.exception
    print(f"whole Train page (AppTest run, all sections): median {statistics.median(page) * 1e3:.0f} ms")


if __name__ == "__main__":
    main()
