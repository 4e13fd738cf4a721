"""Robustness: agents trained on the deterministic cliff, evaluated exactly on perturbed worlds."""

from __future__ import annotations

from collections import OrderedDict
from dataclasses import astuple, dataclass

import streamlit as st

from rlinf.core.config import ConfigError, parse_betas
from rlinf.core.errors import UserError
from rlinf.core.perturb import KINDS
from rlinf.core.policy import TIE_RULES
from rlinf.core.progress import Progress
from rlinf.study.robustness import (
    CONVENTIONS,
    LEGEND,
    METHOD,
    READINGS,
    ROBUST_COLUMNS,
    ROBUST_ENVS,
    RobustConfig,
    RobustResult,
    answer_note,
    comparisons,
    hangs_on,
    headline,
    mechanism_lines,
    robustness,
    shown_agents,
    student_table,
)
from rlinf.viz.robust_figures import TITLES, robust_figure
from ui import downloads, guard, menu, number_fields
from ui.keep import keep
from ui.text import plain
from ui.train_now import train_now

RESULT_KEY = "robust-result"
RUNNING_KEY = "robust-running"
"""Set while the study trains: still set on a later script run, it was cancelled."""
PAGE_MAX_BETAS = 3
PAGE_MAX_SEEDS = 10
PAGE_MAX_REPLICATES = 3
"""This shared server's ceilings: at most 3 βs and 3 blocks of 10 seeds (the CLI takes more)."""
SHARED_RESULTS = 4
"""Ceiling of the studies kept for every session (a few kB each)."""
COVERAGE = ("occupancy_entropy", "cliff_distance", "visited_fraction")
MEASURE = {
    ("discounted", "return"): "expected_return",
    ("discounted", "regret"): "regret",
    ("capped", "return"): "capped_return",
    ("capped", "regret"): "capped_regret",
}


@dataclass(frozen=True)
class Settings:
    """The fields as typed (numbers unchecked: see :func:`checked`)."""

    env: str
    betas: str
    seeds: float
    replicates: float


def controls() -> Settings:
    c1, c2, c3, c4 = st.columns([2, 2, 1, 1])
    env = c1.selectbox("Environment", ROBUST_ENVS, key=keep("robust-env", ROBUST_ENVS[0]))
    betas = c2.text_input(
        f"Soft Q's β (at most {PAGE_MAX_BETAS})",
        key=keep("robust-betas", "3,10"),
        help="β = 1 wanders to the 10,000-step cap while it trains: about 5 s more for 12 seeds.",
    )
    seeds = number_fields.field(c3, "Seeds per block", "robust-seeds", 6, f"6..{PAGE_MAX_SEEDS}")
    replicates = number_fields.field(c4, "Blocks", "robust-replicates", 2, f"1..{PAGE_MAX_REPLICATES}")
    return Settings(env, betas, seeds, replicates)


def checked(s: Settings) -> RobustConfig:
    """The study these fields describe, within this page's ceilings; ConfigError (one line) if not."""
    betas = parse_betas(s.betas, "β")
    if len(betas) > PAGE_MAX_BETAS:
        raise ConfigError(f"at most {PAGE_MAX_BETAS} βs on this page, got {len(betas)}; the CLI takes more")
    return RobustConfig(
        env=s.env,
        betas=betas,
        seeds=number_fields.whole("seeds per block", s.seeds, 6, PAGE_MAX_SEEDS),
        replicates=number_fields.whole("blocks", s.replicates, 1, PAGE_MAX_REPLICATES),
    ).validate()


@st.cache_resource
def shared_results() -> OrderedDict:
    """Studies already run, for every session, by their settings (SHARED_RESULTS newest kept):
    the default answer trains once per server."""
    return OrderedDict()


def study(config: RobustConfig, on_progress: Progress, cancel) -> RobustResult:
    """The study for ``config``: from the shared results, else trained now and kept."""
    kept = shared_results()
    if config not in kept:
        kept[config] = robustness(config, on_progress=on_progress, cancel=cancel)
        while len(kept) > SHARED_RESULTS:
            kept.popitem(last=False)
    return kept[config]


def run(s: Settings, config: RobustConfig) -> None:
    """Train now (ui.train_now); RUNNING_KEY, left set if the script is stopped, says so on the next visit."""

    def says(done: int, total: int) -> str:
        return f"trained {done} of {total} learners; then exact evaluation"

    def work(cancel, on_progress: Progress) -> RobustResult:
        return study(config, on_progress, cancel)

    try:
        result = train_now("robustness study", work, says, len(config.trainings), (RUNNING_KEY, s))
        st.session_state[RESULT_KEY] = (s, result)
    except UserError as exc:
        st.error(plain(exc))


def view() -> tuple[str, str, str, str]:
    c1, c2, c3, c4 = st.columns(4)
    kind = c1.radio("Perturbation", KINDS, horizontal=True, key=keep("robust-kind", KINDS[0]))
    convention = c2.radio(
        "Return",
        CONVENTIONS,
        horizontal=True,
        key=keep("robust-convention", CONVENTIONS[0]),
        help="discounted: E[Σ γᵗ r] at the study's γ = 0.95, finite for a policy that never reaches the goal; "
        "capped: the undiscounted return of an episode cut at the 10,000-step cap, as training cuts it.",
    )
    ties = c3.radio(
        "Hard agents' ties",
        TIE_RULES,
        horizontal=True,
        key=keep("robust-ties", TIE_RULES[0]),
        help="split: equal Q-values share the probability; first: np.argmax's first action (the study's code).",
    )
    reading = c4.radio(
        "Verdict compares",
        READINGS,
        horizontal=True,
        key=keep("robust-reading", READINGS[0]),
        help="level: the returns in the perturbed world; change: each agent's return against its own at p = 0 "
        "(an agent worse on the training world that degrades more slowly counts as more robust).",
    )
    return kind, convention, ties, reading


def charts(r: RobustResult, kind: str, convention: str, ties: str, _reading: str) -> None:
    agents = shown_agents(r, ties)
    left, right = st.columns(2)
    measure = left.radio("Left chart", ("return", "regret"), horizontal=True, key=keep("robust-measure", "regret"))
    name = {"discounted": "", "capped": "capped_"}[convention] + (
        "expected_return" if measure == "return" else "regret"
    )
    name = "capped_return" if name == "capped_expected_return" else name
    cov = right.radio(
        "Coverage", COVERAGE, horizontal=True, key=keep("robust-coverage", COVERAGE[0]), format_func=TITLES.get
    )
    ps = r.config.ps
    exact = [a for a in agents if r.distinct_policies(a) == 1]  # one policy in every seed: no band
    left.plotly_chart(
        robust_figure(
            ps,
            r.series(kind, name, agents),
            kind=kind,
            measure=name,
            optimum=r.optimum_line(kind, name),
            exact=exact,
        ),
        key="robust-return",
    )
    right.plotly_chart(
        robust_figure(ps, r.series(kind, cov, agents), kind=kind, measure=cov, exact=exact), key="robust-cov"
    )


def answer(r: RobustResult, kind: str, convention: str) -> None:
    """The page's answer first: one sentence, then a small table in plain words (rlinf builds both)."""
    st.subheader(plain(headline(r, kind, convention)))
    st.dataframe(student_table(r, kind, convention), hide_index=True, key="robust-answer")
    st.caption(plain(answer_note(r)))


def verdict(r: RobustResult, kind: str, convention: str, ties: str, reading: str) -> None:
    """The method: each comparison's numbers, where the words hang on the conventions, the mechanism."""
    st.caption(plain(METHOD))
    for cmp in comparisons(r, ties, convention, (kind,), reading):
        st.text(cmp.sentence())
    st.caption(
        f"Where the verdict hangs on the conventions: each challenger's word against Q-learning on {kind}, "
        "under both readings, both tie rules and both returns (codes in the legend below)."
    )
    st.dataframe(hangs_on(r, kind), hide_index=True, key="robust-grid")
    loops = r.optimum_loops_from(kind)
    if loops is not None:
        st.caption(
            f"From p = {loops:g} on, the optimum at γ = {r.config.train.gamma:g} itself never reaches the goal on "
            f"{kind}: looping for ever costs less, discounted, than risking the cliff. The discounted regret "
            "then measures against a policy that never arrives; the capped return counts every step to the cap."
        )
    st.markdown("**The study's mechanism: coverage**")
    for line in mechanism_lines(r, kind, convention, ties):
        st.text(line)
    st.dataframe({"code": list(LEGEND), "means": list(LEGEND.values())}, hide_index=True, key="robust-legend")


def download(r: RobustResult) -> None:
    downloads.button(
        st,
        "Download the robustness CSV",
        downloads.table_csv(ROBUST_COLUMNS, r.table),
        rows=r.measures["regret"].size,  # one row per (agent, seed, kind, p)
        file_name="robust.csv",
        key="robust-download",
    )
    st.caption(
        "Columns: " + ", ".join(ROBUST_COLUMNS) + " — the file `python -m rlinf robust --out robust.csv` writes."
    )


menu.page(__file__)
st.title("Robustness: does soft optimality lose less when the world changes?")
st.caption(
    "The study says soft optimality gives 'better robustness (due to wider coverage of states)'. Q-learning, "
    "SARSA and soft Q train with the study's settings (α 0.8, γ 0.95, ε 0.9 → 0.1, 1000 episodes) on the "
    "deterministic cliff; then each learned policy is scored exactly on worlds that slip, blow or move the "
    f"start. This server runs at most {PAGE_MAX_BETAS} βs and {PAGE_MAX_REPLICATES} blocks of {PAGE_MAX_SEEDS} "
    "seeds per study; `rlinf robust` has no such ceiling."
)
with guard.section("The study"):
    settings = controls()
    try:
        config, problem = checked(settings), None
    except ConfigError as exc:
        config, problem = None, str(exc)
        st.error(plain(problem))
    if st.button("Run the study", type="primary", key="robust-run", disabled=problem is not None) and config:
        run(settings, config)
    elif RUNNING_KEY in st.session_state:
        st.session_state.pop(RUNNING_KEY)
        st.warning("The last study was cancelled before it finished (leaving the page or editing a field stops it).")
if RESULT_KEY in st.session_state:
    shown, result = st.session_state[RESULT_KEY]
    if astuple(shown) != astuple(settings):
        st.info("Showing the last study run; the settings above have changed since — press Run to train them.")
    with guard.section("The answer"):
        picked = view()
        answer(result, picked[0], picked[1])
    with guard.section("The charts"):
        charts(result, *picked)
    with guard.section("The verdict"), st.expander("How this is measured: every comparison, the method, the legend"):
        verdict(result, *picked)
    with guard.section("The download"):
        download(result)
else:
    st.info("Press **Run the study**: the defaults (β = 3, 10; 2 blocks of 6 seeds) answer in a few seconds.")
