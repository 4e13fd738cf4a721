"""Exact vs variational inference: hard, soft and posterior policies on the plain and slippery cliff."""

from __future__ import annotations

import streamlit as st

from rlinf.core.config import ConfigError
from rlinf.core.mdp import TabularMDP, compile_env
from rlinf.study.inference import MethodResult, compare
from rlinf.study.inference_words import headline, method_numbers, optimism_caption
from rlinf.viz import figures
from ui import grid_charts, guard, menu
from ui.keep import keep
from ui.number_fields import field, whole
from ui.text import plain

ENV_NAMES = {"CliffWalking-v1": "Deterministic cliff", "CliffWalkingSlippery-v1": "Slippery cliff"}
TITLES = {"hard": "hard (value iteration)", "soft": "soft (variational)", "posterior": "posterior (exact inference)"}
ROLLOUTS, STEP_CAP = (10, 5000), (10, 10_000)
"""What the page computes in a few seconds (the exact solutions are cached per setting)."""


@st.cache_resource
def model(env: str) -> TabularMDP:
    return compile_env(env)


@st.cache_data(max_entries=32)
def results(env: str, beta: float, gamma: float, n: int, max_steps: int, seed: int) -> list[MethodResult]:
    return compare(model(env), beta=beta, gamma=gamma, n_rollouts=n, max_steps=max_steps, seed=seed)


def controls() -> tuple[float, float, int, int]:
    """β, γ, rollouts and step cap, kept across page changes; ConfigError (one line) if not allowed."""
    c1, c2, c3, c4 = st.columns(4)
    beta = c1.select_slider("β", options=[1.0, 2.0, 3.0, 5.0, 10.0, 20.0, 30.0, 100.0], key=keep("inf-beta", 10.0))
    gamma = c2.select_slider("γ", options=[0.9, 0.95, 0.97, 0.99], key=keep("inf-gamma", 0.95))
    n = field(c3, "Rollouts per policy", "inf-n", 300, f"{ROLLOUTS[0]:,}..{ROLLOUTS[1]:,}", step=50.0)
    max_steps = field(c4, "Rollout step cap", "inf-cap", 500, f"{STEP_CAP[0]:,}..{STEP_CAP[1]:,}", step=100.0)
    return (
        float(beta),
        float(gamma),
        whole("rollouts per policy", n, *ROLLOUTS),
        whole("rollout step cap", max_steps, *STEP_CAP),
    )


def policies(res: dict[str, list[MethodResult]], beta: float) -> None:
    """One row per method, one column per world: V (reward units) with π arrows, and the numbers.

    Each world keeps one colour scale for its three pictures.
    """
    pics = {
        env: [figures.agent_picture(model(env), r.solution.q, soft=r.method != "hard", beta=beta) for r in rs]
        for env, rs in res.items()
    }
    ranges = {env: figures.shared_range(p, "v") for env, p in pics.items()}
    for i in range(len(next(iter(res.values())))):  # one row per method: the worlds side by side, or wrapped
        row = grid_charts.row()
        for env in ENV_NAMES:
            r, pic = res[env][i], pics[env][i]
            title = f"{ENV_NAMES[env]}: {TITLES[r.method]}"
            cell = row.container(width="content")
            grid_charts.show(
                figures.value_figure(model(env), pic, title=title, zrange=ranges[env]), f"inf-{env}-{r.method}", cell
            )
            cell.text(method_numbers(r))


menu.page(__file__)
st.title("Exact vs variational inference on the cliff")
st.caption(
    "Three exact solutions of each world; on the slippery cliff a move goes where it was meant with "
    "probability 1/3 and to either side with 1/3 each. The posterior p(a | s, O = 1) conditions the dice on "
    "success too; soft (variational) inference fits the best policy under the real dynamics."
)
with st.expander("Conventions: the backups and the units"):
    st.caption(
        "γ sits inside the exponent of the posterior backup, Q(s,a) = log Σ p(s'|s,a)·exp(β·r + γ·V(s')) "
        "summed over s', with V(s) = log Σ exp Q(s,a) over a; the soft backup is Q(s,a) = Σ p(s'|s,a)·(β·r + "
        "γ·V(s')). Soft and posterior values are drawn in reward units (V/β), on one colour scale per world."
    )
    st.caption(
        "The soft value a policy achieves is its soft objective E[Σ γᵗ·(r + H(π(·|sₜ))/β)] from the start "
        "under the real dynamics: the quantity V(start) promises, in the same units."
    )
with guard.section("The comparison"):
    try:
        settings = controls()
    except ConfigError as exc:
        st.error(plain(exc))
    else:
        res = {env: results(env, *settings, 0) for env in ENV_NAMES}
        worlds = res["CliffWalking-v1"], res["CliffWalkingSlippery-v1"]
        st.subheader(plain(headline(*worlds, settings[0])))  # the answer first, then the pictures
        policies(res, settings[0])
        for paragraph in optimism_caption(*worlds, *settings[:2]):
            st.caption(plain(paragraph))
