"""β sweep: soft Q trained over seeds at each β, the exact soft policy, and the hard levels."""

from __future__ import annotations

from dataclasses import astuple, dataclass

import streamlit as st

from rlinf.core import stats
from rlinf.core.config import (
    MAX_EPISODES,
    MAX_SEEDS,
    MAX_STEP_CAP,
    PARAMS,
    RANGES,
    ConfigError,
    TrainConfig,
    parse_betas,
)
from rlinf.core.errors import UserError
from rlinf.study import sweep_words
from rlinf.study.sweep import DEFAULT_BETAS, MAX_BETAS, SWEEP_COLUMNS, SweepResult, beta_sweep
from rlinf.viz import figures
from ui import downloads, guard, menu, number_fields, widgets
from ui.keep import keep
from ui.text import plain
from ui.train_now import train_now

RESULT_KEY = "beta-sweep-result"
RUNNING_KEY = "beta-sweep-running"
"""Set while a sweep trains: still set on a later script run, the sweep was cancelled."""


@dataclass(frozen=True)
class Settings:
    """What the fields hold, as typed (numbers unchecked: see :func:`checked`)."""

    env: str
    betas: str
    seeds: float
    episodes: float
    gamma: float
    max_steps: float


def controls() -> Settings:
    """The sweep's settings, kept across page changes."""
    c1, c2, c3, c4, c5, c6 = st.columns([2, 3, 1, 1, 1, 2])
    env = c1.selectbox("Environment", widgets.ENV_CHOICES, key=keep("sweep-env", widgets.ENV_CHOICES[0]))
    betas = c2.text_input(
        "β grid (comma-separated)",
        key=keep("sweep-betas", ",".join(f"{b:g}" for b in DEFAULT_BETAS)),
        help=f"Allowed: at most {MAX_BETAS} βs, each in {RANGES['beta']}",
    )
    seeds = number_fields.field(c3, "Seeds", "sweep-seeds", 3, RANGES["seeds"])
    episodes = number_fields.field(c4, "Episodes", "sweep-episodes", 1000, RANGES["episodes"], step=100.0)
    gamma = number_fields.field(c5, "γ", "sweep-gamma", 0.95, RANGES["gamma"], step=0.01)
    max_steps = number_fields.field(
        c6, "Step cap (0 = env's, else 10,000)", "sweep-max-steps", 0, f"0 or {RANGES['max_steps']}", step=1000.0
    )
    return Settings(env, betas, seeds, episodes, gamma, max_steps)


def checked(s: Settings) -> dict:
    """The sweep's arguments, checked with the config's bounds; ConfigError (one line) if not allowed."""
    betas = parse_betas(s.betas, "β")
    if len(betas) > MAX_BETAS:
        raise ConfigError(f"a sweep takes at most {MAX_BETAS} βs, got {len(betas)}")
    args = {
        "env": s.env,
        "betas": betas,
        "seeds": number_fields.whole("seeds", s.seeds, 1, MAX_SEEDS),
        "episodes": number_fields.whole("episodes", s.episodes, 1, MAX_EPISODES),
        "gamma": number_fields.number("γ", s.gamma, PARAMS["gamma"].range),
        "max_steps": number_fields.whole("step cap", s.max_steps, 0, MAX_STEP_CAP) or None,
    }
    TrainConfig(
        env=s.env,
        algo="soft",
        seeds=args["seeds"],
        episodes=args["episodes"],
        gamma=args["gamma"],
        max_steps=args["max_steps"],
    ).validate()
    return args


def run_sweep(s: Settings, args: dict) -> None:
    """Train now, with a progress bar, holding one of this session's training slots; keep the
    result for later reruns. The training runs beside the script (ui.jobs): it stops within a
    second once the tab is gone, the user leaves the page or edits a field (RUNNING_KEY, left
    set, says so on the next visit) or the server shuts down."""
    betas = args["betas"]

    def says(n: int, total: int) -> str:
        now = ["hard Q-learning", *(f"soft Q at β = {b:g}" for b in betas)][n] if n <= len(betas) else ""
        return f"trained {n} of {total} configurations" + (f" · now: {now}" if now else "")

    def work(cancel, on_progress) -> SweepResult:
        return beta_sweep(**args, cancel=cancel, on_progress=on_progress)

    try:
        st.session_state[RESULT_KEY] = (s, train_now("β sweep", work, says, len(betas) + 1, (RUNNING_KEY, s)))
    except UserError as exc:
        st.error(plain(exc))


def cancelled(s: Settings) -> None:
    """Say that a sweep this session started was stopped before it finished."""
    st.warning(
        plain(
            f"The sweep over β = {s.betas} on {s.env} was cancelled before it finished: leaving this "
            "page or changing a setting while it trains stops it. Press Run the sweep to train it again."
        )
    )


def charts(r: SweepResult) -> None:
    """Final return, length and entropy against β, with the hard levels dashed."""
    band = "one seed: no band" if r.base.seeds == 1 else f"{stats.BAND_LABELS[r.band]} over {r.base.seeds} seeds"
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
            y_title=label,
            title=label.capitalize(),
            log_y=log_y,
            hlines={"Q-learning (trained)": r.hard_summary(metric)[0], "hard-optimal (exact)": r.exact_hard[metric]},
        )
        col.plotly_chart(fig, key=f"sweep-{metric}")


def caption(r: SweepResult) -> None:
    """How the answer was measured (rlinf.study.sweep_words), in short paragraphs."""
    for paragraph in sweep_words.measured(r):
        st.caption(plain(paragraph))


def download(r: SweepResult) -> None:
    downloads.button(
        st,
        "Download the sweep CSV",
        downloads.table_csv(SWEEP_COLUMNS, r.to_table),
        rows=len(r.betas) + 1,
        file_name=f"sweep-{r.env.replace('/', '-')}.csv",
        key="sweep-download",
    )
    st.caption(
        "Columns: " + ", ".join(SWEEP_COLUMNS) + ". One row per β (algo = soft) and one for Q-learning "
        "(algo = q, beta empty); the same file `python -m rlinf sweep --out sweep.csv` writes."
    )


menu.page(__file__)
st.title("β sweep: reducing to hard optimality")
st.caption(
    "The study: soft optimality reduces to hard optimality as the magnitude of the rewards grows. "
    "Train soft Q at every β on the same seeds as Q-learning, and compare with the exact policies."
)
with guard.section("The sweep"):
    settings = controls()
    try:
        args, problem = checked(settings), None
    except ConfigError as exc:
        args, problem = None, str(exc)
        st.error(plain(problem))
    if st.button("Run the sweep", type="primary", key="sweep-run", disabled=problem is not None) and args is not None:
        run_sweep(settings, args)
    elif RUNNING_KEY in st.session_state:
        cancelled(st.session_state.pop(RUNNING_KEY))
if RESULT_KEY in st.session_state:
    shown, result = st.session_state[RESULT_KEY]
    if astuple(shown) != astuple(settings):  # by value: each script run defines Settings anew
        st.info("Showing the last sweep run; the settings above have changed since — press Run to train them.")
    with guard.section("The answer"):
        st.subheader(plain(sweep_words.headline(result)))
    with guard.section("The charts"):
        charts(result)
    with guard.section("The caption"):
        caption(result)
    with guard.section("The download"):
        download(result)
else:
    st.info("Press **Run the sweep**: the defaults train in a few seconds.")
