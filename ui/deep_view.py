"""What the deep multi-goal page draws from a run's snapshot: a status line in words and the live
figures (return curves with β marks, rollouts over the plane, Q at a probe state), handed to
ui.live_figures so each one-second refresh updates the same chart nodes."""

from __future__ import annotations

import numpy as np

from rlinf.core.numbers import minus
from rlinf.deep.multigoal_env import GOAL_NAMES, GOALS
from rlinf.deep.pair_programs import ACTION_GRID, PROBES
from rlinf.deep.pair_run import PairSnapshot
from rlinf.viz import deep_figures
from rlinf.viz.plots import run_color
from ui import live_figures

NAMES = {"sac": "SAC (soft, α = 1/β)", "td3": "TD3 (hard)"}
SHORT = {"sac": "SAC", "td3": "TD3"}
COLORS = {"sac": run_color(0), "td3": run_color(1)}
SEED_COLORS = [run_color(i) for i in range(2, 10)]
PROBE_NAMES = [minus(f"s = ({x:g}, {y:g})") for x, y in PROBES]


def status_line(snap: PairSnapshot) -> str:
    """'running · chunk 12 of 80 · 2,400 of 16,000 env steps per seed · β = 0.1', with why it ended."""
    s = snap.settings
    per_chunk = s.chunk * s.num_envs
    head = {"compiling": "compiling the learners (once per server and shape)"}.get(snap.status, snap.status)
    steps = min(snap.chunks_done * per_chunk, s.steps)
    parts = [head, f"chunk {snap.chunks_done} of {s.chunks}", f"{steps:,} of {s.steps:,} env steps per seed"]
    parts.append(f"β = {snap.beta:g}")
    if snap.compile_s is not None:
        parts.append(f"first chunk {snap.compile_s:.1f} s after Start (compile included)")
    if snap.pending is not None:
        parts.append(f"β → {snap.pending:g} at the next chunk")
    if snap.why_stopped:
        parts.append(snap.why_stopped)
    if snap.error:
        parts.append(snap.error)
    return " · ".join(parts)


def learner_lines(snap: PairSnapshot) -> list[str]:
    """Per learner: its training episodes so far and where the latest rollouts ended."""
    out = []
    for v in snap.learners:
        ended = ", ".join(f"{name} {int(np.sum(v.goals == g))}" for g, name in enumerate(GOAL_NAMES))
        out.append(
            f"{SHORT[v.algo]}: {v.episodes:,} training episodes · trajectories drawn: {v.goals.size} · ended at "
            f"{ended}, none {int(np.sum(v.goals < 0))} · goals reached: {len(set(v.goals[v.goals >= 0].tolist()))} of 4"
        )
    return out


def figures(snap: PairSnapshot, probe: int) -> list:
    """Each learner's rollouts and the return curves (a row), then each learner's Q at probe
    state ``probe`` (the next row): the rollouts, the study's Fig. 4.1, come first."""
    out = []
    for v in snap.learners:
        title = f"{SHORT[v.algo]}: rollouts from the start"
        out.append(deep_figures.rollouts_figure(title, v.paths, v.goals, np.asarray(GOALS), SEED_COLORS, size=270))
    curves = [deep_figures.Curve(NAMES[v.algo], v.steps, v.returns, COLORS[v.algo]) for v in snap.learners]
    marks = [(e.step, f"β → {e.beta:g}") for e in snap.events]
    out.append(deep_figures.return_curves(curves, marks, width=380, height=300))
    for v in snap.learners:
        title = f"{SHORT[v.algo]}: Q({PROBE_NAMES[probe]}, a), seed 0"
        out.append(deep_figures.q_contour(title, v.q[probe], ACTION_GRID, v.samples[probe], size=230))
    return out


def empty_planes() -> list:
    """The world before any run: the plane with its four goals, one per learner."""
    none, goals = np.zeros((0, 1, 31, 2)), np.asarray(GOALS)
    titles = [f"{SHORT[a]}: rollouts from the start" for a in SHORT]
    return [deep_figures.rollouts_figure(t, none, np.zeros(0), goals, [], size=270) for t in titles]


def draw(snap: PairSnapshot | None, probe: int) -> None:
    """The live figures; before any run (``snap`` None) or its first chunk, the empty planes, so
    the frame and its plotly.js are loaded when the first trajectories arrive."""
    figs = figures(snap, probe) if snap is not None and snap.learners else empty_planes()
    live_figures.show([live_figures.figure_json(f) for f in figs], key="deep-live")
