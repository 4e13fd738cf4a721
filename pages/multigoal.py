"""Multi-goal exploration: does soft Q-learning cover every goal while Q-learning commits to one?"""

from __future__ import annotations

import streamlit as st

from rlinf import figures, plots
from rlinf.config import ConfigError
from rlinf.export import to_csv_text
from rlinf.goals import GOALS_COLUMNS, SEED_COLUMNS, GoalsResult, distinct_goals, goals_experiment
from rlinf.multigoal import AGENTS, HARD_POLICIES, NONE, OUTCOMES, MultiGoalConfig
from ui import menu

RESULT_KEY = "multigoal-result"
AGENT_NAMES = {"hard": "Q-learning (hard)", "soft": "soft Q-learning"}
HARD_POLICY_NAMES = {"argmax": "arg max, first index on ties (Table 3.1)", "split": "greedy, ties split evenly"}


def controls() -> tuple[MultiGoalConfig, bool]:
    """The experiment's settings and whether Train was pressed."""
    d = MultiGoalConfig()
    c1, c2, c3, c4 = st.columns(4)
    seeds = c1.number_input("Seeds", 1, 30, d.seeds, key="mg-seeds")
    episodes = c2.number_input("Training episodes", 10, 5000, d.pretrain_episodes, step=50, key="mg-episodes")
    beta = c3.number_input("β of the soft agent", 0.1, 100.0, d.beta, 0.5, key="mg-beta")
    n_rollouts = c4.number_input("Rollouts per seed", 10, 1000, d.n_rollouts, step=10, key="mg-rollouts")
    c1, c2 = st.columns(2)
    hard_policy = c1.radio("Hard agent acts by", HARD_POLICIES, format_func=HARD_POLICY_NAMES.get, horizontal=True,
                           key="mg-hard-policy")  # fmt: skip
    perturb = c2.number_input("Perturb each goal's reward by ± (0: exact ties)", 0.0, 1.0, d.perturb, 1e-6,
                              format="%.0e", key="mg-perturb")  # fmt: skip
    run = st.button("Train hard and soft agents", type="primary", key="mg-run")
    config = MultiGoalConfig(seeds=int(seeds), pretrain_episodes=int(episodes), beta=float(beta), n_rollouts=int(n_rollouts),
                             hard_policy=str(hard_policy), perturb=float(perturb))  # fmt: skip
    return config, run


def train(config: MultiGoalConfig) -> None:
    """Train now, in this script run; keep the result so reruns (widget changes) don't retrain."""
    try:
        with st.spinner(f"Training Q-learning and soft Q on MultiGoal, {config.seeds} seeds × {config.pretrain_episodes} episodes ..."):
            st.session_state[RESULT_KEY] = goals_experiment(config.validate())
    except (ConfigError, ValueError) as exc:
        st.error(str(exc))


def summary_caption(r: GoalsResult) -> None:
    """The verdict, computed in rlinf from the per-seed goal entropy and largest share."""
    cfg = r.pretrained.config
    rewards = ", ".join(f"{name} {x:.7g}" for name, x in zip(OUTCOMES, cfg.goal_rewards()))
    st.caption(f"Measured over {cfg.seeds} seeds; hard agents act by {HARD_POLICY_NAMES[cfg.hard_policy]}; goals pay "
               f"{rewards}. Goal entropy and largest share are exact (the policy's probability of ending at each "
               f"goal), not sampled. {r.verdict()}")  # fmt: skip


def seed_table(r: GoalsResult) -> None:
    """Each seed's exact goal distribution, goal entropy and largest goal share."""
    st.dataframe(r.seed_table(), hide_index=True, column_order=SEED_COLUMNS, key="mg-seed-table")
    st.caption("One row per agent and seed, exact: p_north to p_west the probability of ending at each goal (p_none: cut at the "
               "step cap); goal_entropy in nats (ln 4 ≈ 1.39 is an even split) and largest_share among the episodes "
               "that reach a goal; tied_at_start how many first moves share the maximal Q.")  # fmt: skip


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
        table[f"{agent}: distinct goals sampled"] = distinct_goals(r.counts(agent))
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
           "(hard: as chosen below; soft: softmax) is rolled out to see which goals it reaches. Correction: an "
           "earlier version of this page split exact ties evenly when evaluating the hard agent and called \"hard "
           "commits to one goal\" refuted; that reading measured the tie rule (in this symmetric world trained hard "
           "Q can hold bit-for-bit equal values for the four first moves: the tied_at_start column shows when) "
           "and is withdrawn.")  # fmt: skip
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
    seed_table(result)
    histograms(result)
    pictures(result)
    st.download_button("Download rollouts CSV", data=to_csv_text(GOALS_COLUMNS, result.table()), file_name="goals.csv",
                       mime="text/csv", key="mg-dl", on_click="ignore")  # fmt: skip
    st.download_button("Download per-seed CSV", data=to_csv_text(SEED_COLUMNS, result.seed_table()),
                       file_name="goals-seeds.csv", mime="text/csv", key="mg-dl-seeds", on_click="ignore")  # fmt: skip
