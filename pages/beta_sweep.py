"""β sweep: soft Q trained over seeds at each β, the exact soft policy, and the hard levels."""

from __future__ import annotations

import math
from dataclasses import dataclass

import streamlit as st

from rlinf import figures, stats
from rlinf.config import ConfigError
from rlinf.export import to_csv_text
from rlinf.mdp import EnvError
from rlinf.runs import CapacityError
from rlinf.sweep import DEFAULT_BETAS, SWEEP_COLUMNS, SweepResult, beta_sweep, parse_betas
from ui import menu, state, widgets
from ui.text import plain

RESULT_KEY = "beta-sweep-result"


@dataclass(frozen=True)
class Settings:
    env: str
    betas: str
    seeds: int
    episodes: int
    gamma: float
    max_steps: int | None


def controls() -> tuple[Settings, bool]:
    """The sweep's settings and whether Run was pressed."""
    c1, c2, c3, c4, c5, c6 = st.columns([2, 3, 1, 1, 1, 2])
    env = c1.selectbox("Environment", widgets.ENV_CHOICES, key="sweep-env")
    betas = c2.text_input("β grid (comma-separated)", ",".join(f"{b:g}" for b in DEFAULT_BETAS), key="sweep-betas")
    seeds = c3.number_input("Seeds", 1, 20, 3, key="sweep-seeds")
    episodes = c4.number_input("Episodes", 10, 10_000, 1000, step=100, key="sweep-episodes")
    gamma = c5.number_input("γ", 0.0, 0.99, 0.95, 0.01, key="sweep-gamma")
    max_steps = c6.number_input("Step cap (0 = env's, else 10,000)", 0, 100_000, 0, step=1000,
                                key="sweep-max-steps")  # fmt: skip
    run = st.button("Run the sweep", type="primary", key="sweep-run")
    return Settings(env, betas, int(seeds), int(episodes), float(gamma), int(max_steps) or None), run


def run_sweep(s: Settings) -> None:
    """Train now, in this script run, with a progress bar; keep the result for later reruns.
    The sweep holds one of this session's training slots; it ends at the next progress update
    once the tab is gone (Streamlit stops the script) or the server shuts down."""
    try:
        betas = parse_betas(s.betas)
        with state.slot("β sweep") as held:
            bar = st.progress(0.0, text="training hard Q-learning ...")

            def progress(done: int, total: int) -> None:
                if not held.keep_going():
                    raise CapacityError("the server is shutting down: the sweep was stopped")
                following = f" · next: soft Q at β = {betas[done - 1]:g}" if done <= len(betas) else ""
                bar.progress(done / total, text=f"trained {done} of {total} configurations{following}")

            result = beta_sweep(s.env, betas, seeds=s.seeds, episodes=s.episodes, gamma=s.gamma,
                                max_steps=s.max_steps, on_progress=progress)  # fmt: skip
        bar.empty()
        st.session_state[RESULT_KEY] = (s, result)
    except (ConfigError, EnvError, ValueError, CapacityError) as exc:
        st.error(plain(exc))


def fmt(x: float) -> str:
    if not math.isfinite(x):
        return "never ends"
    return f"{x:,.1f}" if abs(x) < 1e6 else f"{x:.2e}"


def charts(r: SweepResult) -> None:
    """Final return, length and entropy against β, with the hard levels dashed."""
    band = f"{stats.BAND_LABELS[r.band]} over {r.base.seeds} seeds"
    specs = (
        ("return", "final return per episode", True),
        ("length", "final episode length (steps)", True),
        ("entropy", "final policy entropy (nats)", False),
    )
    cols = st.columns(3)
    for col, (metric, label, log_y) in zip(cols, specs):
        fig = figures.beta_figure(
            r.betas,
            {f"soft Q (trained, {band})": r.summary(metric), "soft-optimal (exact)": r.exact[metric]},
            y_title=label, title=label.capitalize(), log_y=log_y,
            hlines={"Q-learning (trained)": r.hard_summary(metric)[0], "hard-optimal (exact)": r.exact_hard[metric]},
        )  # fmt: skip
        col.plotly_chart(fig, key=f"sweep-{metric}")


def caption(r: SweepResult) -> None:
    """What was measured: the levels, where soft reaches hard, how much was cut at the cap."""
    mean, lo, hi = r.summary("return")
    hard, hard_lo, hard_hi = r.hard_summary("return")
    reach = r.first_beta_reaching_hard()
    exact_reach = r.first_beta_exact_reaching_hard()
    i_small, i_big = int(r.betas.argmin()), int(r.betas.argmax())
    cut = r.truncated.mean(axis=0)
    reach_txt = (f"from β = {reach:g} on, soft Q's final return is at least Q-learning's less 10%"
                 if reach is not None else "at no β of this grid does soft Q's final return come within 10% of Q-learning's")  # fmt: skip
    exact_txt = (f"the exact soft policy's expected return is within 1% of the hard optimum "
                 f"({fmt(r.exact_hard['return'])}) from β = {exact_reach:g} on"
                 if exact_reach is not None else "the exact soft policy's expected return is never within 1% of the hard optimum")  # fmt: skip
    st.caption(
        f"Measured on {r.env}, {r.base.seeds} seeds × {r.base.episodes} episodes per configuration, "
        f"final value = mean of the last {r.tail} episodes, bands = {stats.BAND_LABELS[r.band]}. "
        f"Q-learning's final return: {fmt(hard)} [{fmt(hard_lo)}, {fmt(hard_hi)}]. "
        f"Soft Q at β = {r.betas[i_small]:g}: {fmt(mean[i_small])} [{fmt(lo[i_small])}, {fmt(hi[i_small])}], "
        f"{cut[i_small]:.0%} of its final episodes cut at the {r.max_steps:,}-step cap; at β = {r.betas[i_big]:g}: "
        f"{fmt(mean[i_big])} [{fmt(lo[i_big])}, {fmt(hi[i_big])}]. {reach_txt[0].upper() + reach_txt[1:]}; "
        f"{exact_txt}. Reducing to hard optimality by scaling the rewards, as a curve."
    )  # fmt: skip


def download(r: SweepResult) -> None:
    st.download_button("Download the sweep CSV", data=to_csv_text(SWEEP_COLUMNS, r.to_table()),
                       file_name=f"sweep-{r.env.replace('/', '-')}.csv", mime="text/csv",
                       key="sweep-download", on_click="ignore")  # fmt: skip
    st.caption("Columns: " + ", ".join(SWEEP_COLUMNS) + ". One row per β (algo = soft) and one for Q-learning "
               "(algo = q, beta empty); the same file `python -m rlinf sweep --out sweep.csv` writes.")  # fmt: skip


menu.page("pages/beta_sweep.py")
st.title("β sweep: reducing to hard optimality")
st.caption("The study: soft optimality reduces to hard optimality as the magnitude of the rewards grows. "
           "Train soft Q at every β on the same seeds as Q-learning, and compare with the exact policies.")  # fmt: skip
settings, pressed = controls()
if pressed:
    run_sweep(settings)
if RESULT_KEY in st.session_state:
    shown, result = st.session_state[RESULT_KEY]
    if shown != settings:
        st.info("Showing the last sweep run; the settings above have changed since — press Run to train them.")
    charts(result)
    caption(result)
    download(result)
else:
    st.info("Press **Run the sweep**: the defaults train in a few seconds.")
