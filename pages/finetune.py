"""Fine-tuning: are pretrained soft policies easier to fine-tune than hard ones (the study's §4)?"""

from __future__ import annotations

import math
from dataclasses import replace

import streamlit as st

from rlinf.core.config import MAX_EPISODES, MAX_SEEDS, PARAMS, RANGES, ConfigError
from rlinf.core.envs import GOAL_NAMES
from rlinf.core.errors import UserError
from rlinf.core.params import Range
from rlinf.core.progress import Progress
from rlinf.study.finetune import (
    CONDITIONS,
    FINETUNE_COLUMNS,
    LEARNERS,
    MAX_REPLICATES,
    FinetuneResult,
    pretrain_finetune,
)
from rlinf.study.finetune_words import LEGEND, by_threshold, headline, power_note, student_table
from rlinf.study.goals import goals_experiment
from rlinf.study.multigoal import HARD_POLICIES, MultiGoalConfig, Pretrained, pretrain
from rlinf.viz import figures
from ui import downloads, guard, menu, number_fields, widgets
from ui.keep import keep
from ui.text import plain
from ui.train_now import train_now

PRETRAINED_KEY = "finetune-pretrained"
RESULT_KEY = "finetune-result"
ALL = "all four"
SIZES = (9, 15, 21)
LEARNER_NAMES = {"q": "Q-learning", "soft": "soft Q"}
HARD_POLICY_NAMES = {"argmax": "arg max, first index on ties (Table 3.1)", "split": "greedy, ties split"}
THRESHOLD = Range(0, 1, open_low=True)
"""The threshold field's values: a fraction of the agent's own optimum."""


def controls() -> tuple[MultiGoalConfig, int]:
    """The settings (all blocks' seeds) and the number of seed blocks, kept across pages; ConfigError if not allowed."""
    d = MultiGoalConfig()
    c1, c2, c3, c4, c5 = st.columns(5)
    seeds = number_fields.field(c1, "Seeds per block", "ft-seeds", d.seeds, RANGES["seeds"])
    pre_eps = number_fields.field(
        c2, "Pretraining episodes", "ft-pretrain", d.pretrain_episodes, RANGES["episodes"], step=50.0
    )
    episodes = number_fields.field(
        c3, "Fine-tuning episodes", "ft-episodes", d.finetune_episodes, RANGES["episodes"], step=50.0
    )
    beta = number_fields.field(c4, "β of the soft agents", "ft-beta", d.beta, RANGES["beta"], step=0.5)
    size = c5.selectbox(
        "World (side)", SIZES, key=keep("ft-size", SIZES[0]), help="Larger worlds make exploring from scratch harder"
    )
    c1, c2, c3, c4, c5 = st.columns([1, 1.2, 1, 1.8, 1])  # the tie rule's name whole at 1400 px
    eps = number_fields.field(c1, "ε while fine-tuning", "ft-eps", d.finetune_eps, RANGES["epsilon"], step=0.05)
    threshold = number_fields.field(
        c2, "Threshold (fraction of own optimum)", "ft-threshold", d.threshold, THRESHOLD.text, step=0.05
    )
    hold = number_fields.field(c3, "Held for (evaluations)", "ft-hold", d.hold, "a whole number >= 1")
    hard_policy = c4.selectbox(
        "Hard learner acts by",
        HARD_POLICIES,
        key=keep("ft-hard-policy", d.hard_policy),
        format_func=HARD_POLICY_NAMES.get,
    )
    blocks = number_fields.field(c5, "Seed blocks (replicates)", "ft-replicates", 2, f"1..{MAX_REPLICATES}")
    blocks = number_fields.whole("seed blocks", blocks, 1, MAX_REPLICATES)
    config = MultiGoalConfig(
        seeds=number_fields.whole("seeds", seeds, 1, MAX_SEEDS),
        pretrain_episodes=number_fields.whole("pretraining episodes", pre_eps, 1, MAX_EPISODES),
        finetune_episodes=number_fields.whole("fine-tuning episodes", episodes, 1, MAX_EPISODES),
        beta=number_fields.number("β", beta, PARAMS["beta"].range),
        size=int(size),
        finetune_eps=number_fields.number("ε", eps, PARAMS["eps_start"].range),
        threshold=number_fields.number("threshold", threshold, THRESHOLD),
        hold=number_fields.whole("held for", hold, 1, MAX_EPISODES),
        hard_policy=str(hard_policy),
    )
    return replace(config, seeds=config.seeds * blocks).validate(), blocks


def pretrain_key(config: MultiGoalConfig) -> MultiGoalConfig:
    """What pretraining depends on: the config with the fine-tuning fields at their defaults."""
    fields = ("goal", "finetune_episodes", "finetune_eps", "threshold", "hold")
    return replace(config, **{f: getattr(MultiGoalConfig(), f) for f in fields})


def pretrained_for(config: MultiGoalConfig, *, train: bool) -> Pretrained | None:
    """The cached pretrained agents for these settings; trained now if ``train``."""
    key = pretrain_key(config)
    cached = st.session_state.get(PRETRAINED_KEY)
    if cached is not None and cached.config == key:
        return cached
    if not train:
        return None
    key = key.validate()
    what = f"Pretraining on MultiGoal (every goal pays), {key.seeds} seeds × {key.pretrain_episodes} episodes"

    def work(cancel, on_progress: Progress) -> Pretrained:
        return pretrain(key, on_progress=on_progress, cancel=cancel)

    st.session_state[PRETRAINED_KEY] = train_now("pretraining", work, lambda n, total: f"{what}: {n} of {total} parts")
    return st.session_state[PRETRAINED_KEY]


def commitments(pre: Pretrained) -> None:
    """Which goal each pretrained seed's policy without exploration goes to, exactly."""
    rows = goals_experiment(pre.config, pre).seed_table()
    table = {"seed": pre.config.seed_list}
    for agent in ("hard", "soft"):
        mine = rows["agent"] == agent
        table[f"{agent}: likeliest goal (share)"] = [
            f"{g} ({p:.0%})" for g, p in zip(rows["top_goal"][mine], rows["largest_share"][mine])
        ]
        table[f"{agent}: goal entropy (nats)"] = [round(float(x), 3) for x in rows["goal_entropy"][mine]]
        table[f"{agent}: first moves tied"] = [int(x) for x in rows["tied_at_start"][mine]]
    st.dataframe(table, hide_index=True, key="ft-commit")
    hard = rows["agent"] == "hard"
    tied = int((rows["tied_at_start"][hard] > 1).sum())
    st.caption(
        plain(
            f"Exact goal distribution of each pretrained seed's policy without exploration; hard agents act by "
            f"{HARD_POLICY_NAMES[pre.config.hard_policy]}. {tied}/{pre.config.seeds} hard seeds hold exactly equal "
            "Q for several first moves (first moves tied > 1): which goal they go to is then the tie rule's "
            "(arg max: the first tied move; split: spread over the tied moves), not a preference they learned."
        )
    )
    st.caption(
        "A hard agent that already goes to the paying goal needs no fine-tuning, so one paying goal alone can "
        "favour whichever agent went there; that is why the default runs all four in turn."
    )


def goal_picker() -> tuple[str, ...]:
    """The paying goal(s): one, or all four in turn (the comparison then averages over them)."""
    choice = st.radio(
        "The goal that pays on the variant", (ALL, *GOAL_NAMES), horizontal=True, key=keep("ft-goal", ALL)
    )
    return GOAL_NAMES if choice == ALL else (choice,)


def finetune(config: MultiGoalConfig, blocks: int, pre: Pretrained, goals: tuple[str, ...]) -> None:
    """Fine-tune now (ui.train_now) and keep the result for reruns."""

    def work(cancel, on_progress: Progress) -> FinetuneResult:
        return pretrain_finetune(
            replace(config, seeds=config.seeds // blocks),
            pre,
            goals=goals,
            on_progress=on_progress,
            replicates=blocks,
            cancel=cancel,
        )

    st.session_state[RESULT_KEY] = train_now("fine-tuning", work, lambda n, total: f"fine-tuning ... {n / total:.0%}")


def curves(r: FinetuneResult, opts: figures.CurveOptions) -> None:
    """The policy's exact expected return and the training return, over (goal, seed) runs with bands."""
    exact = figures.CurveOptions(**{**opts.__dict__, "metric": "return", "smoothing": "none", "x_axis": "episodes"})
    fig = figures.curves_figure(
        [(c, r.evaluation_history(c)) for c in CONDITIONS],
        exact,
        title="Expected return of the policy without exploration (exact), before fine-tuning and after each episode",
        band_over=r.band_over,
    )
    symlog = ", symlog" if "symlog" in (fig.layout.yaxis.title.text or "") else ""
    fig.update_layout(
        xaxis_title_text="fine-tuning episodes (0: before)",
        yaxis_title_text=f"expected return (exact{symlog})",
    )
    run = next(iter(r.runs.values()))
    levels = [(run.threshold_return(f"scratch/{lr}"), LEARNER_NAMES[lr]) for lr in LEARNERS]
    figures.add_levels(fig, [(f"threshold for {name} {level:.2f}", level) for level, name in levels], r.episodes)
    st.plotly_chart(fig, key="ft-eval-curve")
    fig = figures.curves_figure(
        [(c, r.history(c)) for c in CONDITIONS],
        opts,
        title=f"Return of the training episodes (ε = {r.config.finetune_eps:g})",
        band_over=r.band_over,
    )
    st.plotly_chart(fig, key="ft-train-curve")


def episodes(x: float) -> str:
    return "never (censored)" if math.isinf(x) else f"{x:g}"


def summary_tables(r: FinetuneResult) -> None:
    """Reached-and-held counts and censored medians per condition, and medians per paying goal."""
    summary = r.summary()
    rows = {
        "condition": list(CONDITIONS),
        "reached and held": [f"{summary[c]['held']}/{summary[c]['runs']}" for c in CONDITIONS],
        "censored": [summary[c]["censored"] for c in CONDITIONS],
        "median episodes": [episodes(summary[c]["median_episodes"]) for c in CONDITIONS],
        "E[return] before": [round(summary[c]["initial_return"], 2) for c in CONDITIONS],
        "mean E[return] while fine-tuning": [round(summary[c]["mean_return"], 2) for c in CONDITIONS],
        "E[return] at end": [round(summary[c]["final_return"], 2) for c in CONDITIONS],
        "P(goal) at end": [round(summary[c]["final_p_goal"], 3) for c in CONDITIONS],
    }
    st.dataframe(rows, hide_index=True, key="ft-summary")
    st.caption(
        'Over every (paying goal, seed) run; censored runs (never reached and held) count as never ("never": more '
        "than half are). E[return]: the exact expected return without exploration; P(goal): of the paying goal."
    )
    by_goal = r.median_by_goal()
    st.dataframe(
        {"condition": list(CONDITIONS), **{g: [episodes(by_goal[c][g]) for c in CONDITIONS] for g in r.runs}},
        hide_index=True,
        key="ft-by-goal",
    )
    st.caption("Median episodes to reach and hold the threshold, per paying goal.")


def answer(r: FinetuneResult) -> None:
    """The page's answer first: one sentence, a table in plain words, the threshold's say (rlinf builds all)."""
    st.subheader(plain(headline(r)))
    st.dataframe(student_table(r), hide_index=True, key="ft-answer")
    st.caption(plain(power_note(r)))
    st.caption("The same runs judged at three thresholds (nothing retrained): a word that moves hangs on it.")
    st.dataframe(by_threshold(r), hide_index=True, key="ft-thresholds")


def result_caption(r: FinetuneResult) -> None:
    """The thresholds and the verdict's numbers, both computed in rlinf.study.finetune."""
    run = next(iter(r.runs.values()))
    levels = "; ".join(
        f"{LEARNER_NAMES[lr]} {run.threshold_return(f'scratch/{lr}'):.2f} (optimum {run.optimum[lr]:.2f})"
        for lr in LEARNERS
    )
    st.caption(
        plain(
            f"Paying goal(s): {', '.join(r.runs)} (+10; the other goals end the episode with 0), on the "
            f"{r.config.size}×{r.config.size} world. Each run must reach within {1 - r.config.threshold:g} × "
            f"|optimum| of its own learner's optimum and hold it for {r.config.hold} evaluations: {levels}."
        )
    )
    st.caption(
        plain(
            f"The Q-learning policy acts by {HARD_POLICY_NAMES[r.config.hard_policy]}; because tied Q can decide "
            "the comparison, the same Q-learning runs are also evaluated with the other tie rule (no retraining), "
            "and the tie rules must agree."
        )
    )
    st.caption(
        plain(
            "One unit is one pretrained seed: the median over its goals of hard − soft episodes, sign-tested in "
            f"each of {r.replicates} disjoint seed block(s), Holm-corrected over each learner's tests; robust only "
            "if every block agrees."
        )
    )
    for line in r.verdict_lines():
        st.text(line)
    st.dataframe(r.verdict_rows(), hide_index=True, key="ft-verdict")
    st.caption(
        "Per (learner, seed block): agents where soft / hard pretraining was faster, the block's sign test, the "
        "verdict over blocks, the median per-agent difference (positive: soft faster) with the sign test's "
        "interval, and each arm's median episodes over every (goal, seed) pair."
    )
    st.dataframe({"code": list(LEGEND), "means": list(LEGEND.values())}, hide_index=True, key="ft-legend")


menu.page(__file__)
st.title("Fine-tuning pretrained policies")
st.caption(
    'The study\'s §4: soft policies are "easier to fine-tune for more specific tasks". Hard and soft agents '
    "are pretrained on MultiGoal with every goal paying, then trained on a variant where only one goal pays."
)
st.caption(
    "To compare pretrainings, not learners, each pretraining is fine-tuned by both Q-learning (on Q, or Q/β for "
    "soft) and soft Q (on β·Q, or Q), beside both learners from scratch; every condition uses the same constant "
    "ε and, per seed, the same fresh random stream. Progress is the exact expected return of the policy "
    "without exploration before fine-tuning and after each episode."
)
config: MultiGoalConfig | None = None
blocks, goals = 1, ()
with guard.section("The settings"):
    try:
        config, blocks = controls()
    except ConfigError as exc:
        st.error(plain(exc))
if config is not None:
    with guard.section("Pretraining"):
        try:
            if st.button("1 · Pretrain", key="ft-pretrain-run"):
                pretrained_for(config, train=True)
        except UserError as exc:
            st.error(plain(exc))
        pre = pretrained_for(config, train=False)
        if pre is None:
            st.info("Press **1 · Pretrain** to see which goal each pretrained seed goes to, or go straight to step 2.")
        else:
            commitments(pre)
    with guard.section("Fine-tuning"):
        goals = goal_picker()
        config = replace(config, goal=goals[0])
        if st.button("2 · Fine-tune on the variant", type="primary", key="ft-run"):
            try:
                finetune(config, blocks, pretrained_for(config, train=True), goals)
                if pre is None:
                    st.rerun()  # redraw with the pretrained seeds' goals above
            except UserError as exc:
                st.error(plain(exc))
result: FinetuneResult | None = st.session_state.get(RESULT_KEY)
if result is not None:
    if config is None or result.config != config or result.replicates != blocks or tuple(result.runs) != goals:
        st.caption("Showing the last run; the settings above have changed since — press 2 to rerun.")
    with guard.section("The answer"):
        answer(result)
    with guard.section("The result"), st.expander("How this is measured: the numbers, the method, the legend"):
        result_caption(result)
    with st.expander("Curve options", expanded=False), guard.section("Curve options"):
        opts = widgets.curve_options("ft")
    with guard.section("The curves"):
        curves(result, opts)
    with guard.section("The tables"):
        summary_tables(result)
    with guard.section("The download"):
        downloads.button(
            st,
            "Download fine-tuning CSV",
            downloads.table_csv(FINETUNE_COLUMNS, result.table),
            rows=len(result.runs) * len(CONDITIONS) * result.config.seeds * result.config.finetune_episodes,
            file_name="finetune.csv",
            key="ft-dl",
        )
