"""Multi-goal exploration: does soft Q-learning cover every goal while Q-learning commits to one?"""

from __future__ import annotations

import streamlit as st

from rlinf.core.config import MAX_EPISODES, MAX_SEEDS, PARAMS, RANGES, ConfigError
from rlinf.core.envs import MULTIGOAL_GOAL_REWARD
from rlinf.core.errors import UserError
from rlinf.core.params import Range
from rlinf.study.goals import GOALS_COLUMNS, SEED_COLUMNS, GoalsResult, distinct_goals, goals_experiment
from rlinf.study.multigoal import AGENTS, HARD_POLICIES, NONE, OUTCOMES, MultiGoalConfig
from rlinf.viz import figures, plots
from ui import downloads, grid_charts, guard, menu, number_fields
from ui.keep import keep
from ui.text import plain
from ui.train_now import train_now

RESULT_KEY = "multigoal-result"
AGENT_NAMES = {"hard": "Q-learning (hard)", "soft": "soft Q-learning"}
HARD_POLICY_NAMES = {"argmax": "arg max, first index on ties (Table 3.1)", "split": "greedy, ties split evenly"}
PERTURB = Range(0, MULTIGOAL_GOAL_REWARD, shown=f"[0, {MULTIGOAL_GOAL_REWARD:g})")
"""The perturbation field's values (a goal's reward stays positive; the config refuses the bound itself)."""


def controls() -> MultiGoalConfig:
    """The experiment's settings, kept across page changes; ConfigError (one line) if a value
    is not allowed (the fields have no bounds: :mod:`ui.number_fields`)."""
    d = MultiGoalConfig()
    c1, c2, c3, c4 = st.columns(4)
    seeds = number_fields.field(c1, "Seeds", "mg-seeds", d.seeds, RANGES["seeds"])
    episodes = number_fields.field(
        c2, "Training episodes", "mg-episodes", d.pretrain_episodes, RANGES["episodes"], step=50.0
    )
    beta = number_fields.field(c3, "β of the soft agent", "mg-beta", d.beta, RANGES["beta"], step=0.5)
    n_rollouts = number_fields.field(
        c4, "Rollouts per seed", "mg-rollouts", d.n_rollouts, RANGES["episodes"], step=10.0
    )
    c1, c2 = st.columns(2)
    hard_policy = c1.radio(
        "Hard agent acts by",
        HARD_POLICIES,
        format_func=HARD_POLICY_NAMES.get,
        horizontal=True,
        key=keep("mg-hard-policy", d.hard_policy),
    )
    perturb = number_fields.field(
        c2,
        "Perturb each goal's reward by ± (0: exact ties)",
        "mg-perturb",
        d.perturb,
        PERTURB.text,
        step=1e-6,
        fmt="%.0e",
    )
    return MultiGoalConfig(
        seeds=number_fields.whole("seeds", seeds, 1, MAX_SEEDS),
        pretrain_episodes=number_fields.whole("training episodes", episodes, 1, MAX_EPISODES),
        beta=number_fields.number("β", beta, PARAMS["beta"].range),
        n_rollouts=number_fields.whole("rollouts", n_rollouts, 1, MAX_EPISODES),
        hard_policy=str(hard_policy),
        perturb=number_fields.number("perturbation", perturb, PERTURB),
    ).validate()


def train(config: MultiGoalConfig) -> None:
    """Train now, holding one of the session's training slots, with a progress bar; keep the
    result so reruns (widget changes) don't retrain. The training runs beside the script
    (ui.jobs): it stops within a second once the tab is gone, the user leaves or edits a field."""
    what = f"Q-learning and soft Q on MultiGoal, {config.seeds} seeds × {config.pretrain_episodes} episodes"

    def says(done: int, total: int) -> str:
        return f"training {what}: {done} of {total} parts" if done else f"training {what} ..."

    def work(cancel, on_progress) -> GoalsResult:
        return goals_experiment(config, on_progress=on_progress, cancel=cancel)

    try:
        st.session_state[RESULT_KEY] = train_now("multi-goal training", work, says)
    except UserError as exc:
        st.error(plain(exc))


def summary_caption(r: GoalsResult) -> None:
    """The verdict, computed in rlinf from the per-seed goal entropy and largest share."""
    cfg = r.pretrained.config
    rewards = ", ".join(f"{name} {x:.7g}" for name, x in zip(OUTCOMES, cfg.goal_rewards()))
    st.subheader(plain(r.headline()))
    st.caption(
        plain(
            f"Measured over {cfg.seeds} seeds; hard agents act by {HARD_POLICY_NAMES[cfg.hard_policy]}; goals pay "
            f"{rewards}. Goal entropy and largest share are exact (the policy's probability of ending at each "
            "goal), not sampled."
        )
    )
    for line in r.verdict_lines():
        st.caption(plain(line))


def seed_table(r: GoalsResult) -> None:
    """Each seed's exact goal distribution, goal entropy and largest goal share."""
    shares = {c: st.column_config.NumberColumn(c, format="%.3g") for c in SEED_COLUMNS if c.startswith("p_")}
    st.dataframe(  # "%.3g": a p_none of 1e-10 fits its column (written out it was cut to "0000000001")
        r.seed_table(), hide_index=True, column_order=SEED_COLUMNS, column_config=shares, key="mg-seed-table"
    )
    st.caption(
        "One row per agent and seed, exact: p_north to p_west the probability of ending at each goal "
        "(p_none: cut at the "
        "step cap); goal_entropy in nats (ln 4 ≈ 1.39 is an even split) and largest_share among the episodes "
        "that reach a goal; tied_at_start how many first moves share the maximal Q."
    )


def histograms(r: GoalsResult) -> None:
    """Which goal the rollouts reached: summed over seeds, then seed by seed."""
    totals = {AGENT_NAMES[a]: r.counts(a).sum(axis=0) for a in AGENTS}
    st.plotly_chart(
        plots.bar_histogram(OUTCOMES, totals, title="Where rollouts ended (all seeds)", y_title="rollouts"),
        key="mg-hist",
    )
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


def download_buttons(r: GoalsResult) -> None:
    """The rollouts and per-seed CSVs, each built only when its button is pressed."""
    cfg = r.pretrained.config
    downloads.button(
        st,
        "Download rollouts CSV",
        downloads.table_csv(GOALS_COLUMNS, r.table),
        rows=len(AGENTS) * cfg.seeds * cfg.n_rollouts,
        file_name="goals.csv",
        key="mg-dl",
    )
    downloads.button(
        st,
        "Download per-seed CSV",
        downloads.table_csv(SEED_COLUMNS, r.seed_table),
        rows=len(AGENTS) * cfg.seeds,
        file_name="goals-seeds.csv",
        key="mg-dl-seeds",
    )


def pictures(r: GoalsResult) -> None:
    """Visits during training, and V with the policy's arrows, for both agents side by side."""
    pre = r.pretrained
    labels = ["mean over seeds"] + [f"seed {s}" for s in pre.config.seed_list]
    choice = st.selectbox("V and arrows of", labels, key="mg-pic-seed")
    pics = {}
    for agent in AGENTS:
        state = pre.states[agent]
        q = state.q.mean(axis=0) if choice == labels[0] else state.q[labels.index(choice) - 1]
        pics[agent] = figures.agent_picture(
            pre.mdp, q, state.visits.sum(axis=0), soft=agent == "soft", beta=pre.config.beta
        )
    v_range = figures.shared_range(list(pics.values()), "v")
    st.caption(
        "Soft agents are drawn in reward units (V = log Σ exp Q / β). Averaging Q over seeds hides a "
        "seed's commitment: pick one seed to see it."
    )
    row = grid_charts.row()  # side by side, or wrapped where the page is too narrow for both
    for agent in AGENTS:
        fig = figures.value_figure(pre.mdp, pics[agent], title=f"{AGENT_NAMES[agent]}: V(s), π(a|s)", zrange=v_range)
        grid_charts.show(fig, f"mg-v-{agent}", row)
    row = grid_charts.row()
    for agent in AGENTS:
        fig = figures.visits_figure(
            pre.mdp, pics[agent], title=f"{AGENT_NAMES[agent]}: visits while training (all seeds)"
        )
        grid_charts.show(fig, f"mg-visits-{agent}", row)


menu.page(__file__)
st.title("Multi-goal exploration")
st.caption(
    "The study's §4: inference-version RL explores multi-goal, multi-mode worlds. On rlinf/MultiGoal-v0 "
    "(9×9, start in the centre, four goals at the edge midpoints, +10 each, −1 a step) Q-learning and soft "
    "Q-learning train with the study's α, γ and ε schedule; then each seed's policy without exploration "
    "(hard: as chosen below; soft: softmax) is rolled out to see which goals it reaches."
)
st.caption(
    "How the hard agent breaks ties decides what it does here: in this symmetric world trained hard Q can "
    "hold bit-for-bit equal values for the four first moves (the tied_at_start column shows when), so both "
    "rules are offered below."
)
config: MultiGoalConfig | None = None
with guard.section("The settings"):
    try:
        config = controls()
    except ConfigError as exc:
        st.error(plain(exc))
    fresh = st.button("Train hard and soft agents", type="primary", key="mg-run", disabled=config is None)
    if fresh and config:
        train(config)
result: GoalsResult | None = st.session_state.get(RESULT_KEY)
if result is None:
    st.info("Press **Train hard and soft agents** (a few seconds).")
else:
    if result.pretrained.config != config:
        st.caption("Showing the last run; the settings above have changed since — press Train to rerun.")
    sections = (
        ("The verdict", summary_caption),
        ("The seed table", seed_table),
        ("The histograms", histograms),
        ("The pictures", pictures),
        ("The downloads", download_buttons),
    )
    # the training is over in a moment; drawing its eight seeds' charts and pictures is the wait
    # a user sees (5 s measured): a bar says so, section by section, on the run that trained
    bar = st.progress(0.0, text="Trained: drawing the results …") if fresh else None
    for i, (name, draw) in enumerate(sections):
        if bar is not None:
            bar.progress(i / len(sections), text=f"Trained: drawing {name.lower()} ({i + 1} of {len(sections)})")
        with guard.section(name):
            draw(result)
    if bar is not None:
        bar.empty()
