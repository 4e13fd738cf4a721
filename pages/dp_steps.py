"""Watch the solvers: value iteration, soft VI and the exact posterior, sweep by sweep, beside a learner."""

from __future__ import annotations

import plotly.graph_objects as go
import streamlit as st

from rlinf.core.config import PARAMS, RANGES
from rlinf.core.dp_steps import METHODS, Record, live_states, record
from rlinf.core.errors import UserError
from rlinf.core.mdp import TabularMDP, compile_env
from rlinf.store.learner import StoredLearner, episode_gaps, gaps, load_learner
from rlinf.store.runstore import RunStore
from rlinf.viz import dp_figures
from ui import grid_charts, menu, number_fields, state, widgets
from ui.dp_captions import (
    CONVENTIONS,
    THRESHOLD,
    approach_caption,
    gap_caption,
    headline,
    learner_caption,
    sweep_caption,
)
from ui.text import plain

GRID_ENVS = ("CliffWalking-v1", "CliffWalkingSlippery-v1", "FrozenLake-v1", "FrozenLake8x8-v1", "rlinf/MultiGoal-v0")
MAX_SWEEPS = 5000  # sweeps kept per method; a backup still moving after this many is "not converged"
RATES = (1, 2, 4, 8)
NO_RUN = ""


@st.cache_resource(max_entries=16)
def model(env: str) -> TabularMDP:
    return compile_env(env)


@st.cache_resource(max_entries=12)  # a world at the sweep cap holds ~30 MB of sweeps
def records(mdp_key: str, beta: float, gamma: float, as_printed: bool, _mdp: TabularMDP) -> dict[str, Record]:
    """Every sweep of the three backups, shared by all sessions; ``mdp_key`` names ``_mdp`` (id and edits)."""
    return {m: record(_mdp, m, beta=beta, gamma=gamma, max_sweeps=MAX_SWEEPS, as_printed=as_printed) for m in METHODS}


@st.cache_resource(max_entries=512)
def grid_figure(
    mdp_key: str,
    beta: float,
    gamma: float,
    as_printed: bool,
    method: str,
    j: int,
    zrange: tuple[float, float],
    _mdp: TabularMDP,
    _rec: Record,
) -> go.Figure:
    """Sweep j of one method on the grid, built once for every session: drawing is the cost, not solving."""
    changed = _rec.changed_most(j, live_states(_mdp))
    title = f"{dp_figures.METHOD_NAMES[method]} · sweep {j}" + (" · as printed" if as_printed else "")
    return dp_figures.sweep_figure(_mdp.grid, _rec.v[j], _rec.pi[j], changed, title=title, zrange=zrange)


def learner(run_id: str) -> StoredLearner | None:
    store = state.store()
    return None if store is None else load_learner(store, run_id)


def backups_latex() -> None:
    """The two soft backups side by side (and the hard one), so the one difference is visible."""
    left, right = st.columns(2)
    left.markdown("**Soft VI (variational)**: the expectation of the next value")
    left.latex(r"Q_{k+1}(s,a) = \mathbb{E}_{s' \sim p(\cdot|s,a)}\big[\beta r + \gamma V_k(s')\big]")
    right.markdown("**Exact posterior**: the log of the expected exponentiated next value")
    right.latex(r"Q_{k+1}(s,a) = \log \mathbb{E}_{s' \sim p(\cdot|s,a)}\big[e^{\beta r + \gamma V_k(s')}\big]")
    st.latex(
        r"V_{k+1}(s) = \log \sum_a e^{Q_{k+1}(s,a)}, \quad \pi_{k+1}(a|s) = e^{Q_{k+1}(s,a) - V_{k+1}(s)}"
        r"\qquad\text{hard: } V_{k+1}(s) = \max_a \mathbb{E}\big[r + \gamma V_k(s')\big]"
    )
    st.caption(
        "In log space the backward message β_t(s) = p(O_t:T = 1 | s_t) of the graphical model is "
        "V = log Σ_a exp Q: each sweep passes it one step further back. Values are drawn in reward units "
        "(V/β for the soft ones)."
    )
    st.caption(
        "Where the dice matter — the slippery cliff's edge — log E[exp(·)] is carried by the lucky outcome, so "
        "the posterior walks next to the edge; E[·] weighs the fall too, so the variational policy keeps away. "
        "On deterministic dynamics the two coincide."
    )


def controls(store: RunStore | None) -> tuple[str, float, float, bool, int, str]:
    """World, β, γ, colour scale, play rate and the stored run to set beside the solvers."""
    runs = [] if store is None else [r for r in store.list_runs() if r.env in GRID_ENVS]
    names = {
        r.run_id: f"{widgets.ALGO_NAMES.get(r.algo, r.algo)}{' (as printed)' if r.config.get('as_printed') else ''}"
        f" on {r.env} · {r.run_id}"
        for r in runs
    }
    c = st.columns([2.6, 2.6, 1.75, 1.75, 1.7])  # the World box holds "CliffWalkingSlippery-v1" at 1400 px
    run_id = c[0].selectbox(
        "Learner from the run store", [NO_RUN, *names], key="dp-run", format_func=lambda i: names.get(i, "none")
    )
    help_ = "With a learner chosen, its own world (edits included) is solved."
    if run_id:  # the learner's world, said as it is; the user's own choice is kept for later
        learned = {r.run_id: r.env + (" (edited)" if r.config.get("edits") else "") for r in runs}[run_id]
        c[1].selectbox("World", [learned], key="dp-env-learner", disabled=True, help=help_)
    env = st.session_state.setdefault("dp-env", GRID_ENVS[1])
    if not run_id:
        env = c[1].selectbox("World", GRID_ENVS, key="dp-env", help=help_)
    # No widget bounds: a value outside them would be silently replaced; the page checks it instead.
    beta = number_fields.field(c[2], "β (reward scale)", "dp-beta", 10.0, RANGES["beta"])
    gamma = number_fields.field(c[3], "γ (discount)", "dp-gamma", 0.95, RANGES["gamma"], step=0.01)
    rate = c[4].select_slider("Sweeps per second", RATES, value=4, key="dp-rate")
    shared = (
        st.radio("Colour scale", ["shared by the three methods", "one per method"], horizontal=True, key="dp-scale")
        == "shared by the three methods"
    )
    return env, beta, gamma, shared, int(rate), run_id


def step() -> None:
    st.session_state["dp-n"] = st.session_state.get("dp-n", 0) + 1
    st.session_state["dp-k"] = st.session_state["dp-n"]


def jump(total: int) -> None:
    st.session_state.update({"dp-n": total, "dp-k": total, "dp-play": False})


def reset() -> None:
    st.session_state.update({"dp-n": 0, "dp-k": 0, "dp-play": False})


def set_playing(playing: bool) -> None:
    st.session_state["dp-play"] = playing


def buttons(total: int) -> None:
    n, playing = st.session_state["dp-n"], st.session_state.get("dp-play", False)
    c = st.columns(4)
    c[0].button("Step one sweep", key="dp-step", on_click=step, disabled=n >= total, icon=":material/skip_next:")
    c[1].button(
        "Pause" if playing else "Play",
        key="dp-play-btn",
        on_click=set_playing,
        args=(not playing,),
        disabled=n >= total,
        icon=":material/pause:" if playing else ":material/play_arrow:",
    )
    c[2].button("Jump to convergence", key="dp-jump", on_click=jump, args=(total,), icon=":material/fast_forward:")
    c[3].button("Reset", key="dp-reset", on_click=reset, icon=":material/replay:")


def view(
    mdp_key: str,
    mdp: TabularMDP,
    recs: dict[str, Record],
    other: dict[str, Record] | None,
    as_printed: bool,
    shared: bool,
    found: StoredLearner | None,
    total: int,
) -> None:
    """The sweep shown: one grid per method, the learner, its gaps and the convergence curves.

    ``recs`` are solved ``as_printed`` (the learner's convention); ``other`` in the other one, for
    the learner's gaps on both sides (None without a learner)."""
    if st.session_state.get("dp-play", False):
        step()
        if st.session_state["dp-n"] >= total:
            st.session_state["dp-play"] = False
            st.rerun(scope="app")  # the next full run builds the view without a timer
    n = st.session_state["dp-n"]
    if n > 0:
        st.slider("Sweep shown (of those computed)", 0, n, key="dp-k", disabled=st.session_state.get("dp-play", False))
    k = st.session_state["dp-k"]
    st.caption(f"Sweep {k} of {n} computed" + (" — V_0, no policy yet: press Step or Play." if k == 0 else ""))
    geom = mdp.grid
    ranges = {m: dp_figures.value_range(geom, r.v) for m, r in recs.items()}
    if shared:
        ranges = dict.fromkeys(recs, dp_figures.value_range(geom, *[r.v for r in recs.values()]))
    row = grid_charts.row()
    for m, rec in recs.items():
        j = min(k, rec.n_sweeps)
        fig = grid_figure(mdp_key, rec.beta, rec.gamma, as_printed, m, j, ranges[m], mdp, rec)
        grid_charts.show(fig, f"dp-grid-{m}", row, caption=sweep_caption(rec, j))
    st.caption("Red outlines: the cells whose V changed most in this sweep (at least half the largest change).")
    st.plotly_chart(
        dp_figures.convergence_figure({m: r.residuals[:n] for m, r in recs.items()}, shown=k, threshold=THRESHOLD),
        key="dp-convergence",
    )
    learner_panel(mdp, recs, other, found, (n, k), ranges)


def learner_panel(
    mdp: TabularMDP,
    recs: dict[str, Record],
    other: dict[str, Record] | None,
    found: StoredLearner | None,
    at: tuple[int, int],
    ranges: dict[str, tuple[float, float]],
) -> None:
    if found is None:
        st.info(
            "Choose a learner from the run store above to set its Q beside the solvers "
            "(train one on the Train page, or with `python -m rlinf train --save`)."
        )
        return
    episodes, last = [int(e) for e in found.episodes], len(found.episodes) - 1
    i = last
    if last > 0:
        chosen = st.select_slider(
            "Q after episode k (the snapshots the run store kept)", episodes, value=episodes[-1], key="dp-episode"
        )
        i = episodes.index(chosen)
    seeds: list[int | None] = [None, *found.seeds]
    seed = st.selectbox(
        "Seed",
        seeds,
        key="dp-seed",
        disabled=i != last,
        format_func=lambda s: "mean Q over seeds" if s is None else str(s),
        help="Earlier episodes keep only the mean Q over seeds.",
    )
    v, pi = found.picture(seed) if i == last else found.snapshot(i)
    algo = widgets.ALGO_NAMES.get(found.algo, found.algo)
    who = "mean Q over seeds" if seed is None or i != last else f"seed {seed}"
    title = f"{algo} after episode {episodes[i]} · {who}"
    fig = dp_figures.sweep_figure(mdp.grid, v, pi, [], title=title, zrange=ranges[found.matching_method])
    grid_charts.show(fig, "dp-learner")
    st.caption(learner_caption(found, episodes[i], len(episodes)))
    n, k = at  # sweeps computed, sweep shown
    gap = {m: gaps(r, v, mdp)[: n + 1] for m, r in recs.items()}
    st.plotly_chart(dp_figures.gap_figure(gap, shown=k), key="dp-gap")
    st.caption(gap_caption(found, gap, k))
    approach = {m: episode_gaps(found, r) for m, r in recs.items()}
    st.plotly_chart(dp_figures.episode_gap_figure(approach, found.episodes, shown=episodes[i]), key="dp-approach")
    st.caption(approach_caption(found, approach, other, episodes[i], i))


menu.page(__file__)
st.title("Watch the solvers, sweep by sweep")
st.caption(
    "Value iteration, soft value iteration (variational inference) and the exact posterior, one Bellman "
    "backup of every state at a time, from V_0 = 0 (as printed, terminal cells hold log|A| from sweep 0 on)."
)
backups_latex()
store = state.store()
env, beta, gamma, shared, rate, run_id = controls(store)
try:
    beta = number_fields.number("β", beta, PARAMS["beta"].range)
    gamma = number_fields.number("γ", gamma, PARAMS["gamma"].range)
    found = learner(run_id) if run_id else None
    mdp = found.mdp if found is not None else model(env)
    mdp_key = found.mdp_key if found is not None else env
    as_printed = found is not None and found.as_printed
    recs = records(mdp_key, beta, gamma, as_printed, mdp)
    other = records(mdp_key, beta, gamma, not as_printed, mdp) if found is not None else None
except UserError as exc:
    st.error(f"Cannot solve this world: {plain(str(exc))}")
    st.stop()
if run_id and found is None:
    st.warning("That run has no saved Q-table yet (no chunk finished, or it was imported): its world is not shown.")
if as_printed:
    st.info(f"This learner was trained as printed: the three solvers below are solved {CONVENTIONS[True]}.")
else:
    who = "like this learner" if found is not None else "no learner picked"
    st.caption(f"The three solvers below are solved {CONVENTIONS[False]} ({who}).")
st.subheader(plain(headline(recs, env if found is None else f"the world of run {found.run_id}")))
total = max(r.n_sweeps for r in recs.values())
moving = [dp_figures.METHOD_NAMES[m] for m, r in recs.items() if not r.converged]
if moving:
    st.warning(
        f"{', '.join(moving)}: still moving after {MAX_SWEEPS:,} sweeps at γ = {gamma:g}, shown up to there. "
        "At γ = 1 a soft value can grow without bound (the entropy bonus outweighs the step cost): "
        "use γ < 1 for a fixed point."
    )
st.session_state.setdefault("dp-n", 0)
st.session_state["dp-n"] = min(st.session_state["dp-n"], total)
st.session_state["dp-k"] = min(st.session_state.get("dp-k", 0), st.session_state["dp-n"])
buttons(total)
playing = st.session_state.get("dp-play", False)
st.fragment(run_every=1.0 / rate if playing else None)(view)(
    mdp_key, mdp, recs, other, as_printed, shared, found, total
)
