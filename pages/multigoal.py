"""Multi-goal exploration: does soft Q-learning cover every goal while Q-learning commits to one?"""

from __future__ import annotations

import numpy as np
import streamlit as st

from rlinf import figures, plots
from rlinf.config import ConfigError
from rlinf.export import to_csv_text
from rlinf.multigoal import AGENTS, GOALS_COLUMNS, NONE, OUTCOMES, GoalsResult, MultiGoalConfig, distinct_goals, goals_experiment
from ui import menu

RESULT_KEY = "multigoal-result"
AGENT_NAMES = {"hard": "Q-learning (hard)", "soft": "soft Q-learning"}


def controls() -> tuple[MultiGoalConfig, bool]:
    """The experiment's settings and whether Train was pressed."""
    d = MultiGoalConfig()
    c1, c2, c3, c4 = st.columns(4)
    seeds = c1.number_input("Seeds", 1, 30, d.seeds, key="mg-seeds")
    episodes = c2.number_input("Training episodes", 10, 5000, d.pretrain_episodes, step=50, key="mg-episodes")
    beta = c3.number_input("β of the soft agent", 0.1, 100.0, d.beta, 0.5, key="mg-beta")
    n_rollouts = c4.number_input("Rollouts per seed", 10, 1000, d.n_rollouts, step=10, key="mg-rollouts")
    run = st.button("Train hard and soft agents", type="primary", key="mg-run")
    config = MultiGoalConfig(seeds=int(seeds), pretrain_episodes=int(episodes), beta=float(beta), n_rollouts=int(n_rollouts))
    return config, run


def train(config: MultiGoalConfig) -> None:
    """Train now, in this script run; keep the result so reruns (widget changes) don't retrain."""
    try:
        with st.spinner(f"Training Q-learning and soft Q on MultiGoal, {config.seeds} seeds × {config.pretrain_episodes} episodes ..."):
            st.session_state[RESULT_KEY] = goals_experiment(config.validate())
    except (ConfigError, ValueError) as exc:
        st.error(str(exc))


def summary_caption(r: GoalsResult) -> None:
    """The measured numbers behind "soft covers every mode, hard commits to one"."""
    s, n = r.summary(), r.pretrained.config.seeds
    hard, soft = s["hard"], s["soft"]
    if soft["distinct_goals"] > hard["distinct_goals"] + 0.5:
        verdict = "Soft covered more goals than hard on this run."
    elif abs(soft["distinct_goals"] - hard["distinct_goals"]) <= 0.5:
        verdict = ("On this run hard and soft covered about as many goals: the claim that hard commits to one goal "
                   "is not borne out here.")  # fmt: skip
    else:
        verdict = "On this run hard covered more goals than soft."
    st.caption(
        f"Measured over {n} seeds × {r.pretrained.config.n_rollouts} rollouts of the policy without exploration: "
        f"soft reached {soft['distinct_goals']:.2f} distinct goals on average per seed vs hard "
        f"{hard['distinct_goals']:.2f}; seeds that used ≥ 2 goals: soft {soft['seeds_multi_goal']}/{n}, hard "
        f"{hard['seeds_multi_goal']}/{n}; goal entropy (ln 4 = {np.log(4):.2f} is an even split) soft "
        f"{soft['goal_entropy']:.2f}, hard {hard['goal_entropy']:.2f}; mean rollout length soft "
        f"{soft['mean_length']:.1f}, hard {hard['mean_length']:.1f} steps (4 is the shortest). Hard seeds whose "
        f"learned Q ties exactly between several first moves (so greedy, breaking ties at random, splits its "
        f"rollouts): {hard['seeds_tied_at_start']}/{n}. {verdict}"
    )  # fmt: skip


def histograms(r: GoalsResult) -> None:
    """Which goal the rollouts reached: summed over seeds, then seed by seed."""
    totals = {AGENT_NAMES[a]: r.counts(a).sum(axis=0) for a in AGENTS}
    st.plotly_chart(plots.bar_histogram(OUTCOMES, totals, title="Where rollouts ended (all seeds)", y_title="rollouts"),
                    key="mg-hist")  # fmt: skip
    seeds = [f"seed {s}" for s in r.pretrained.config.seed_list]
    cols = st.columns(2)
    for col, agent in zip(cols, AGENTS):
        c = r.counts(agent)
        by_goal = {name: c[:, g] for g, name in enumerate(OUTCOMES) if g < NONE or c[:, NONE].any()}
        fig = plots.bar_histogram(seeds, by_goal, title=f"{AGENT_NAMES[agent]}: goals per seed", y_title="rollouts")
        col.plotly_chart(fig, key=f"mg-seeds-{agent}")
    table = {"seed": r.pretrained.config.seed_list}
    for agent in AGENTS:
        table[f"{agent}: distinct goals"] = distinct_goals(r.counts(agent))
    st.dataframe(table, hide_index=True, key="mg-table")


def pictures(r: GoalsResult) -> None:
    """Visits during training, and V with the policy's arrows, for both agents side by side."""
    pre = r.pretrained
    labels = ["mean over seeds"] + [f"seed {s}" for s in pre.config.seed_list]
    choice = st.selectbox("V and arrows of", labels, key="mg-pic-seed")
    pics = {}
    for agent in AGENTS:
        state = pre.states[agent]
        q = state.q.mean(axis=0) if choice == labels[0] else state.q[labels.index(choice) - 1]
        pics[agent] = figures.agent_picture(pre.mdp, q, state.visits.sum(axis=0), soft=agent == "soft", beta=pre.config.beta)
    v_range = figures.shared_range(list(pics.values()), "v")
    st.caption("Soft agents are drawn in reward units (V = log Σ exp Q / β). Averaging Q over seeds hides a "
               "seed's commitment: pick one seed to see it.")  # fmt: skip
    cols = st.columns(2)
    for col, agent in zip(cols, AGENTS):
        fig = figures.value_figure(pre.mdp, pics[agent], title=f"{AGENT_NAMES[agent]}: V(s), π(a|s)", zrange=v_range)
        col.plotly_chart(fig, key=f"mg-v-{agent}")
    cols = st.columns(2)
    for col, agent in zip(cols, AGENTS):
        fig = figures.visits_figure(pre.mdp, pics[agent], title=f"{AGENT_NAMES[agent]}: visits while training (all seeds)")
        col.plotly_chart(fig, key=f"mg-visits-{agent}")


menu.page("pages/multigoal.py")
st.title("Multi-goal exploration")
st.caption("The study's §4: inference-version RL explores multi-goal, multi-mode worlds. On rlinf/MultiGoal-v0 "
           "(9×9, start in the centre, four goals at the edge midpoints, +10 each, −1 a step) Q-learning and soft "
           "Q-learning train with the study's α, γ and ε schedule; then each seed's policy without exploration "
           "(greedy with ties broken at random, or softmax) is rolled out to see which goals it reaches.")  # fmt: skip
config, run = controls()
if run:
    train(config)
result: GoalsResult | None = st.session_state.get(RESULT_KEY)
if result is None:
    st.info("Press **Train hard and soft agents** (a few seconds).")
else:
    if result.pretrained.config != config:
        st.caption("Showing the last run; the settings above have changed since — press Train to rerun.")
    summary_caption(result)
    histograms(result)
    pictures(result)
    st.download_button("Download rollouts CSV", data=to_csv_text(GOALS_COLUMNS, result.table()), file_name="goals.csv",
                       mime="text/csv", key="mg-dl", on_click="ignore")  # fmt: skip
