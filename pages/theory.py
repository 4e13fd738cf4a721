"""Theory: Table 3.1 side by side, the graphical model, and why β = 1 wanders on the cliff."""

from __future__ import annotations

import streamlit as st

from rlinf.core.exact import Evaluation, Solution, evaluate, solve
from rlinf.core.mdp import TabularMDP, compile_env
from rlinf.core.numbers import fmt
from rlinf.study import theory_words
from rlinf.study.sweep import THEORY_BETAS, first_beta_within, hard_level, length_fall, step_balance, theory_curve
from rlinf.viz import figures
from ui import grid_charts, guard, menu
from ui.keep import keep
from ui.text import plain

ENV = "CliffWalking-v1"


@st.cache_resource
def model() -> TabularMDP:
    return compile_env(ENV)


@st.cache_resource(max_entries=64)
def exact_at(beta: float, gamma: float) -> tuple[Solution, Evaluation, Evaluation]:
    """The soft-optimal solution at (β, γ), its exact evaluation and the hard policy's: computed
    once for the answer, the caption and the picture that all read them."""
    sol = solve(model(), "soft", beta=beta, gamma=gamma)
    return sol, evaluate(model(), sol.pi), hard_level(model(), gamma)


@st.cache_data(max_entries=8)
def curve(gamma: float, as_printed: bool = False) -> dict:
    return theory_curve(model(), THEORY_BETAS, gamma, as_printed=as_printed)


def table_3_1() -> None:
    """The study's Table 3.1, with γ and β written in (the study's has neither: β = 1, no γ) and max, not arg
    max, for V."""
    st.subheader("Table 3.1: standard and soft Q-learning")
    left, right = st.columns(2)
    left.markdown("**Standard Q-learning** (hard optimality)")
    left.latex(r"Q(s,a) = r(s,a) + \gamma\,\mathbb{E}_{s' \sim p(s'|s,a)}\left[V(s')\right]")
    left.latex(r"V(s) = \max_a Q(s,a)")
    left.latex(r"\pi(a|s) = \delta\!\left(a = \arg\max_a Q(s,a)\right)")
    right.markdown("**Soft Q-learning** (soft optimality, β = reward scale)")
    right.latex(r"Q(s,a) = \beta\, r(s,a) + \gamma\,\mathbb{E}_{s' \sim p(s'|s,a)}\left[V(s')\right]")
    right.latex(r"V(s) = \log \sum_a \exp Q(s,a)")
    right.latex(r"\pi(a|s) = \exp\left(Q(s,a) - V(s)\right)")
    st.caption(
        plain(
            "Written in here: the study's Table 3.1 has Q(s,a) = r(s,a) + E[V(s')] in both columns, with no "
            "discount γ and no β (it is the β = 1, γ = 1 case); this page writes γ into both and β·r into the soft "
            "column."
        )
    )
    st.caption(
        plain(
            "The study's table also writes V(s) = arg max Q; the value is the max (the arg max is the action). As β "
            "grows, log Σ exp approaches max and the softmax approaches the arg max."
        )
    )


def graphical_model() -> None:
    st.subheader("The graphical model")
    st.markdown("Add a binary *optimality* variable $O_t$ to every step, with")
    st.latex(r"p(O_t = 1 \mid s_t, a_t) \propto \exp\left(\beta\, r(s_t, a_t)\right)")
    st.markdown("Conditioning on $O_{1:T} = 1$ gives a posterior over whole trajectories:")
    st.latex(
        r"p(\tau \mid O_{1:T}=1) \propto \Big[p(s_1)\prod_t p(s_{t+1}\mid s_t,a_t)\Big]"
        r"\exp\Big(\beta \sum_t r(s_t,a_t)\Big)"
    )
    st.markdown("Fitting a policy $q(a|s)$ under the real dynamics to that posterior maximises the ELBO")
    st.latex(
        r"\mathbb{E}_{\tau\sim q}\Big[\sum_t \beta\, r(s_t,a_t) - \log q(a_t|s_t)\Big]"
        r" = \mathbb{E}_{\tau\sim q}\Big[\sum_t \beta\, r(s_t,a_t) + \mathcal{H}\big(q(\cdot|s_t)\big)\Big]"
    )
    st.markdown(
        "whose solution is the soft column of Table 3.1: reward *plus entropy*, every step. "
        "On deterministic dynamics this is the exact posterior; on stochastic dynamics it is the "
        "variational answer (see the *Exact vs variational* page)."
    )


def wander_controls() -> tuple[float, float]:
    c1, c2 = st.columns(2)
    beta = c1.select_slider(
        "β", options=[0.1, 0.3, 0.5, 1.0, 1.2, 1.5, 2.0, 3.0, 5.0, 10.0, 30.0, 100.0], key=keep("theory-beta", 1.0)
    )
    gamma = c2.select_slider("γ", options=[0.9, 0.95, 0.97, 0.99], key=keep("theory-gamma", 0.95))
    return float(beta), float(gamma)


def answer(beta: float, gamma: float) -> None:
    """The section's answer first: does the exact soft-optimal policy wander at this β?"""
    _, ev, hard = exact_at(beta, gamma)
    st.subheader(plain(theory_words.headline(beta, ev.expected_length, hard.expected_length, step_balance(model()))))


def step_trade(beta: float) -> None:
    """The per-step bargain: at most log|A| nats of entropy against β·|step reward| of cost."""
    bal = step_balance(model())
    c1, c2, c3 = st.columns(3)
    c1.metric(f"entropy bonus per step, log |A| = log {bal.n_actions}", f"{bal.entropy_bonus:.3f}")
    c2.metric(f"step cost, β·{-bal.step_reward:g}", f"{-beta * bal.step_reward:.3f}")
    net = bal.net(beta)
    c3.metric(
        "soft reward of one uniform step (heuristic)",
        f"{net:+.3f}",
        delta="a uniform step gains" if net > 0 else "a uniform step loses",
        delta_arrow="up" if net > 0 else "down",  # the arrow follows the sign, the colour stays neutral
        delta_color="gray",
    )
    verdict = ("greater than" if net > 0 else "less than") if net != 0 else "equal to"
    st.caption(
        f"A heuristic. On {ENV} a step costs {bal.step_reward:g} and there are {bal.n_actions} actions. At "
        f"β = {beta:g} a uniformly random step earns log {bal.n_actions} = {bal.entropy_bonus:.3f} nats of "
        f"entropy, {verdict} its cost β·{-bal.step_reward:g} = {-beta * bal.step_reward:.3f}: such a step adds "
        f"{net:+.3f} to the soft objective."
    )
    st.caption(
        f"This suggests that below β = log {bal.n_actions} / {-bal.step_reward:g} = {bal.threshold_beta:.3f} "
        "walking around pays and the goal (which ends the stream of bonuses) is worth avoiding. It is only a "
        "heuristic: the soft-optimal policy is not uniform, and the exact curves below show what it really "
        "does at every β."
    )


def exact_curves(beta: float, gamma: float) -> None:
    """The exact soft-optimal policy's expected length, return and entropy against β."""
    c, printed = curve(gamma), curve(gamma, as_printed=True)
    sol, ev, hard = exact_at(beta, gamma)
    bal = step_balance(model())
    mark = (bal.threshold_beta, f"heuristic β = log |A| = {bal.threshold_beta:.3f}")
    cols = st.columns(3)
    lengths = {
        "soft-optimal, V(goal) = 0": c["expected_length"],
        f"soft-optimal, V(goal) = log {bal.n_actions} (study's code)": printed["expected_length"],
    }
    cols[0].plotly_chart(
        figures.beta_figure(
            c["beta"],
            lengths,
            y_title="expected episode length (steps)",
            title="Expected episode length (exact)",
            hlines={"hard-optimal (exact)": hard.expected_length},
            log_y=True,
            vline=mark,
        ),
        key="theory-length",
    )
    cols[1].plotly_chart(
        figures.beta_figure(
            c["beta"],
            {"soft-optimal (exact)": c["expected_return"]},
            y_title="expected return",
            title="Expected return",
            hlines={"hard-optimal (exact)": hard.expected_return},
            log_y=True,
            vline=mark,
        ),
        key="theory-return",
    )
    cols[2].plotly_chart(
        figures.beta_figure(
            c["beta"],
            {"soft-optimal (exact)": c["mean_entropy"]},
            y_title="mean policy entropy (nats)",
            title="Policy entropy along the way",
            hlines={f"log |A| = {bal.entropy_bonus:.3f}": bal.entropy_bonus},
            vline=mark,
        ),
        key="theory-entropy",
    )
    pic = figures.agent_picture(model(), sol.q, soft=True, beta=beta)
    length, ret = c["expected_length"], c["expected_return"]
    within = first_beta_within(c["beta"], length, hard.expected_length)
    settles = f"β ≈ {within:.2f}" if within is not None else "no β of the grid"
    st.caption(
        f"Computed now by soft value iteration at γ = {gamma:g} on {len(c['beta'])} values of β from "
        f"{c['beta'][0]:g} to {c['beta'][-1]:g}. At β = {beta:g} the soft-optimal policy's episode lasts "
        f"{fmt(ev.expected_length)} steps on average, for a return of {fmt(ev.expected_return)}; the "
        f"hard-optimal policy takes {fmt(hard.expected_length)} steps for {fmt(hard.expected_return)}. "
        f"At β = {c['beta'][0]:g} the expected length is {fmt(length[0])}; it first drops to within twice "
        f"the shortest path at {settles}, and at β = {c['beta'][-1]:g} it is {fmt(length[-1])} steps "
        f"(return {fmt(ret[-1])})."
    )
    length_caption(c, printed, bal.threshold_beta, gamma)
    title = f"Exact soft-optimal policy at β = {beta:g}: V/β (reward units), π as arrows, greedy path in red"
    grid_charts.show(figures.value_figure(model(), pic, title=title, path=True), "theory-policy")


def length_caption(c: dict, printed: dict, heuristic_beta: float, gamma: float) -> None:
    """Where the exact expected length really falls, for both terminal conventions, against the heuristic's β."""
    parts = []
    for name, rows in (("V(goal) = 0", c), (f"V(goal) = log {model().n_actions}", printed)):
        f = length_fall(rows, heuristic_beta)
        ends = "ends with probability 1" if f.ends_at == f.n_betas else f"ends at {f.ends_at} of {f.n_betas} β"
        below = fmt(f.below_heuristic) if f.below_heuristic is not None else "not on the grid"
        parts.append(
            f"with {name} the soft-optimal policy {ends}; its expected length falls from {fmt(f.first)} "
            f"steps at β = {rows['beta'][0]:g} to {fmt(f.last)} at β = {rows['beta'][-1]:g}, steepest between "
            f"β = {f.lo:.2f} and {f.hi:.2f} (÷{f.factor:,.1f}); at the largest grid β below {heuristic_beta:.3f} "
            f"it is {below} steps"
        )
    for part in parts:
        st.caption(f"Exact, at γ = {gamma:g}, on {len(c['beta'])} values of β: {part}.")


menu.page(__file__)
st.title("Why soft Q-learning wanders: the theory, computed")
st.caption(
    "Soft Q-learning is inference in a graphical model where p(O = 1 | s, a) ∝ exp(β·r); "
    "this page derives it and computes, exactly, what the soft-optimal policy does as β varies."
)
with guard.section("Table 3.1"):
    table_3_1()
st.divider()
with guard.section("The graphical model"):
    graphical_model()
st.divider()
st.subheader("Why β = 1 wanders on the cliff")
with guard.section("The exact curves"):
    beta, gamma = wander_controls()
    answer(beta, gamma)
    step_trade(beta)
    exact_curves(beta, gamma)
