"""Fine-tuning: are pretrained soft policies easier to fine-tune than hard ones (the study's §4)?"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import plotly.graph_objects as go
import streamlit as st

from rlinf import figures
from rlinf.config import ConfigError
from rlinf.envs import GOAL_NAMES
from rlinf.export import to_csv_text
from rlinf.multigoal import (
    CONDITIONS,
    FINETUNE_COLUMNS,
    NONE,
    OUTCOMES,
    FinetuneResult,
    MultiGoalConfig,
    Pretrained,
    committed_goals,
    pretrain,
    pretrain_finetune,
)
from ui import menu, widgets

PRETRAINED_KEY = "finetune-pretrained"
RESULT_KEY = "finetune-result"
COMMIT_SHARE = 0.9  # a seed "committed" to a goal when at least this share of its rollouts end there


def controls() -> MultiGoalConfig:
    """The experiment's settings (the paying goal is picked further down, once pretrained)."""
    d = MultiGoalConfig()
    c1, c2, c3, c4, c5, c6 = st.columns(6)
    seeds = c1.number_input("Seeds", 1, 30, d.seeds, key="ft-seeds")
    pre_eps = c2.number_input("Pretraining episodes", 10, 5000, d.pretrain_episodes, step=50, key="ft-pretrain")
    episodes = c3.number_input("Fine-tuning episodes", 10, 3000, d.finetune_episodes, step=50, key="ft-episodes")
    beta = c4.number_input("β of the soft agents", 0.1, 100.0, d.beta, 0.5, key="ft-beta")
    eps = c5.number_input("ε while fine-tuning", 0.0, 1.0, d.finetune_eps, 0.05, key="ft-eps")
    threshold = c6.number_input("Threshold (× optimum)", 0.05, 1.0, d.threshold, 0.05, key="ft-threshold")
    return MultiGoalConfig(seeds=int(seeds), pretrain_episodes=int(pre_eps), finetune_episodes=int(episodes),
                           beta=float(beta), finetune_eps=float(eps), threshold=float(threshold))  # fmt: skip


def pretrain_key(config: MultiGoalConfig) -> MultiGoalConfig:
    """What pretraining depends on: the config with the fine-tuning fields at their defaults."""
    d = MultiGoalConfig()
    return replace(config, goal=d.goal, finetune_episodes=d.finetune_episodes, finetune_eps=d.finetune_eps,
                   threshold=d.threshold)  # fmt: skip


def pretrained_for(config: MultiGoalConfig, *, train: bool) -> Pretrained | None:
    """The cached pretrained agents for these settings; trained now if ``train``."""
    key = pretrain_key(config)
    cached = st.session_state.get(PRETRAINED_KEY)
    if cached is not None and cached.config == key:
        return cached
    if not train:
        return None
    with st.spinner(f"Pretraining on MultiGoal (every goal pays), {key.seeds} seeds × {key.pretrain_episodes} episodes ..."):
        st.session_state[PRETRAINED_KEY] = pretrain(key.validate())
    return st.session_state[PRETRAINED_KEY]


def commitments(pre: Pretrained) -> dict[str, list[str]]:
    """Show which goal each pretrained seed's policy without exploration went to; return, per
    agent, the goals some seed committed to."""
    table = {"seed": pre.config.seed_list}
    committed = {}
    for agent in ("hard", "soft"):
        counts = committed_goals(pre, agent, seed=pre.config.seed)
        share = counts / counts.sum(axis=1, keepdims=True)
        labels, goals = [], []
        for row in share:
            best = int(np.argmax(row))
            if row[best] >= COMMIT_SHARE and best < NONE:
                labels.append(f"{OUTCOMES[best]} ({row[best]:.0%})")
                goals.append(OUTCOMES[best])
            else:
                labels.append("split: " + ", ".join(f"{OUTCOMES[g]} {p:.0%}" for g, p in enumerate(row) if p > 0))
        table[f"{agent}: goal committed to"] = labels
        committed[agent] = sorted(set(goals), key=OUTCOMES.index)
    st.dataframe(table, hide_index=True, key="ft-commit")
    hard = committed["hard"]
    st.caption(f"A seed committed to a goal when ≥ {COMMIT_SHARE:.0%} of its 100 rollouts end there. Hard seeds "
               f"committed to: {', '.join(hard) if hard else 'none (every hard seed split its rollouts)'}.")  # fmt: skip
    return committed


def goal_picker(committed: dict[str, list[str]]) -> str:
    """The paying goal, each option saying how many hard seeds it is the committed goal of."""
    hard = committed["hard"]

    def label(goal: str) -> str:
        return f"{goal} (a goal some hard seed committed to)" if goal in hard else f"{goal} (no hard seed committed to it)"

    uncommitted = [g for g in GOAL_NAMES if g not in hard]
    default = GOAL_NAMES.index(uncommitted[0]) if uncommitted else 0
    return st.radio("The only goal that pays on the variant", GOAL_NAMES, index=default, format_func=label,
                    horizontal=True, key="ft-goal")  # fmt: skip


def finetune(config: MultiGoalConfig, pre: Pretrained) -> None:
    """Fine-tune now, in this script run, with a progress bar; keep the result for reruns."""
    bar = st.progress(0.0, text="fine-tuning ...")
    try:
        result = pretrain_finetune(config.validate(), pre,
                                   on_progress=lambda f: bar.progress(f, text=f"fine-tuning ... {f:.0%}"))  # fmt: skip
        st.session_state[RESULT_KEY] = result
    except (ConfigError, ValueError) as exc:
        st.error(str(exc))
    bar.empty()


def curves(r: FinetuneResult, opts: figures.CurveOptions) -> None:
    """The policy's exact expected return and the training return, over seeds with bands."""
    exact = figures.CurveOptions(**{**opts.__dict__, "smoothing": "none", "x_axis": "episodes"})
    fig = figures.curves_figure([(c, r.evaluation[c]) for c in CONDITIONS], exact,
                                title="Expected return of the policy without exploration (exact), after each episode")  # fmt: skip
    fig.add_trace(go.Scatter(x=[0, r.config.finetune_episodes - 1], y=[r.threshold_return] * 2, mode="lines",
                             name=f"threshold {r.threshold_return:.2f}", line=dict(color="grey", dash="dash")))  # fmt: skip
    st.plotly_chart(fig, key="ft-eval-curve")
    fig = figures.curves_figure([(c, r.training[c]) for c in CONDITIONS], opts,
                                title=f"Return of the training episodes (ε = {r.config.finetune_eps:g})")  # fmt: skip
    st.plotly_chart(fig, key="ft-train-curve")


def threshold_tables(r: FinetuneResult) -> None:
    """Episodes-to-threshold per seed, and the summary with means."""
    ett = r.episodes_to_threshold()
    per_seed = {"seed": r.config.seed_list, **{c: [None if math.isnan(x) else int(x) for x in ett[c]] for c in CONDITIONS}}
    summary = r.summary()
    def col(field: str, digits: int) -> list[float | None]:
        return [None if math.isnan(summary[c][field]) else round(summary[c][field], digits) for c in CONDITIONS]

    rows = {
        "condition": list(CONDITIONS),
        "reached": [f"{summary[c]['reached']}/{summary[c]['seeds']}" for c in CONDITIONS],
        "mean episodes": col("mean_episodes", 1),
        "median": col("median_episodes", 1),
        "E[return] before": col("initial_return", 2),
        "E[return] at end": col("final_return", 2),
        "P(goal) at end": col("final_p_goal", 3),
    }
    st.dataframe(rows, hide_index=True, key="ft-summary")
    st.caption("Mean and median over the seeds that reached the threshold; E[return] is the policy without "
               "exploration's exact expected return, P(goal) its probability of ending at the paying goal.")  # fmt: skip
    st.dataframe(per_seed, hide_index=True, key="ft-per-seed")
    st.caption("Episodes to threshold per seed (None: never within the fine-tuning episodes; 0: already there "
               "before fine-tuning).")  # fmt: skip


def result_caption(r: FinetuneResult) -> None:
    s = r.summary()

    def part(c: str) -> str:
        row = s[c]
        mean = "—" if math.isnan(row["mean_episodes"]) else f"{row['mean_episodes']:.1f}"
        return f"{c} {mean} ({row['reached']}/{row['seeds']} seeds)"

    hard, soft = s["hard-pretrained"]["mean_episodes"], s["soft-pretrained"]["mean_episodes"]
    if math.isnan(hard) or math.isnan(soft):
        verdict = ""
    elif soft < hard:
        verdict = " On this run the soft pretrained agents reached the threshold sooner than the hard ones."
    else:
        verdict = (" On this run the soft pretrained agents were not faster than the hard ones: the claim that soft "
                   "policies are easier to fine-tune is not borne out here.")  # fmt: skip
    st.caption(
        f"Only {r.config.goal} pays (+10; the other goals end the episode with 0). Threshold: expected return ≥ "
        f"{r.threshold_return:.2f} ({r.config.threshold:g} × the exact optimum {r.optimum:.2f}; the exact soft-optimal "
        f"policy at β = {r.config.beta:g} gets {r.soft_optimum:.2f}). Mean episodes to threshold: "
        + "; ".join(part(c) for c in CONDITIONS) + "." + verdict
    )  # fmt: skip


menu.page("pages/finetune.py")
st.title("Fine-tuning pretrained policies")
st.caption("The study's §4: soft policies are \"easier to fine-tune for more specific tasks\". Hard and soft agents "
           "are pretrained on MultiGoal with every goal paying, then trained on a variant where only one goal pays, "
           "starting from their pretrained Q (with a fresh random stream), beside the same learners from scratch. "
           "All four conditions fine-tune with the same constant ε; progress is the exact expected return of the "
           "policy without exploration after each episode.")  # fmt: skip
config = controls()
if st.button("1 · Pretrain", key="ft-pretrain-run"):
    pretrained_for(config, train=True)
pre = pretrained_for(config, train=False)
committed = commitments(pre) if pre is not None else {"hard": []}
if pre is None:
    st.info("Press **1 · Pretrain** to see which goal each pretrained seed committed to, or go straight to step 2.")
goal = goal_picker(committed)
config = replace(config, goal=goal)
if st.button("2 · Fine-tune on the variant", type="primary", key="ft-run"):
    try:
        finetune(config, pretrained_for(config, train=True))
        if pre is None:
            st.rerun()  # redraw with the pretrained seeds' commitments above
    except (ConfigError, ValueError) as exc:
        st.error(str(exc))
result: FinetuneResult | None = st.session_state.get(RESULT_KEY)
if result is not None:
    if result.config != config:
        st.caption("Showing the last run; the settings above have changed since — press 2 to rerun.")
    result_caption(result)
    with st.expander("Curve options", expanded=False):
        opts = widgets.curve_options("ft")
    curves(result, opts)
    threshold_tables(result)
    st.download_button("Download fine-tuning CSV", data=to_csv_text(FINETUNE_COLUMNS, result.table()),
                       file_name="finetune.csv", mime="text/csv", key="ft-dl", on_click="ignore")  # fmt: skip
