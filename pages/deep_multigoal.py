"""Deep: multi-goal. SAC against TD3 on Haarnoja et al. 2017's continuous multi-goal world,
trained in the background and drawn live: return curves, rollouts over the plane, Q at a probe."""

from __future__ import annotations

import streamlit as st

from rlinf.core.config import ConfigError
from rlinf.core.errors import UserError
from rlinf.deep import jaxcheck
from ui import guard, menu, number_fields
from ui.keep import keep
from ui.text import plain

COMPILE_NOTE = (
    "The first Start on a server compiles the two learners' programs (JAX/XLA, once per shape; the status says "
    "'compiling'): 20 s measured at load 3 on this 2-core machine, 30–60 s while it is shared. After that a Start "
    "of the same seeds and rollouts compiles nothing (β and the steps do not change the shape): its first "
    "trajectories came 0.5 s after Start and were drawn within 2–8 s in chromium."
)

menu.page(__file__)
st.title("Deep: multi-goal")
st.caption(
    "The study's Fig. 4.1 with function approximation (Haarnoja et al. 2017's world): a point starts at the origin "
    "of [−7, 7]², moves by a velocity in [−1, 1]², pays 30·|a|² + d² a step (d: distance to the nearest goal) and "
    "gets +10 at any of four goals, 30 steps. Soft actor-critic (α = 1/β) and TD3, its hard twin (the same "
    "networks, replay and budget), train side by side; after every chunk both are rolled out from the start."
)
if jaxcheck.missing():
    st.error(jaxcheck.INSTALL_HINT)
    st.stop()

from rlinf.deep.pair_run import PairSettings  # noqa: E402  (JAX: only once the extra is known present)
from ui import deep_runs, deep_view  # noqa: E402

D = PairSettings()


def settings() -> PairSettings | None:
    """The run's settings from the fields; None (and one st.error line) when one is not allowed."""
    c1, c2, c3, c4 = st.columns(4)
    seeds = number_fields.field(c1, "Seeds per learner", "dmg-seeds", D.seeds, "1..8")
    steps = number_fields.field(c2, "Env steps per seed", "dmg-steps", D.steps, "1,000..500,000", step=1000.0)
    beta = number_fields.field(c3, "β (SAC's temperature is 1/β)", "dmg-beta", D.beta, "[0.001, 1000]", step=0.05)
    rollouts = number_fields.field(c4, "Rollouts per seed", "dmg-rollouts", D.rollouts, "1..64")
    try:
        return PairSettings(
            seeds=number_fields.whole("seeds per learner", seeds, 1, 8),
            steps=number_fields.whole("env steps per seed", steps, 1_000, 500_000),
            beta=float(beta),
            rollouts=number_fields.whole("rollouts per seed", rollouts, 1, 64),
        ).validate()
    except ConfigError as exc:
        st.error(plain(exc))
        return None


def buttons(chosen: PairSettings | None) -> None:
    """Start, Stop, and β applied to the training run from its next chunk."""
    run = deep_runs.current()
    training = run is not None and run.alive
    c1, c2, c3, _ = st.columns([1, 1, 2, 4])
    if c1.button("Start", type="primary", key="dmg-start", disabled=training or chosen is None):
        try:
            if chosen is None:
                raise ConfigError("fix the settings above first")
            deep_runs.start(chosen)
        except UserError as exc:  # the caps, a run still training
            st.error(plain(exc))
        else:
            st.rerun()  # the buttons change and the live view starts ticking
    if c2.button("Stop", key="dmg-stop", disabled=not training) and run is not None:
        run.stop("stopped by you")
        run.join(3.0)
        st.rerun()
    if c3.button("Apply β while it trains", key="dmg-beta-apply", disabled=not training) and run is not None:
        try:
            run.set_beta(st.session_state["dmg-beta"])
        except ConfigError as exc:
            st.error(plain(exc))


def live() -> None:
    """The run's words and pictures, refreshed every second while it trains."""
    run = deep_runs.current()
    if run is None:
        st.info("Press **Start** to train SAC and TD3 (the default run takes well under a minute once compiled).")
        deep_view.draw(None, 0)
        return
    training = run.alive

    @st.fragment(run_every=1.0 if training else None)
    def tick() -> None:
        snap = run.snapshot()
        st.text(deep_view.status_line(snap))
        for line in deep_view.learner_lines(snap):
            st.text(line)
        probe = st.session_state.get("dmg-probe", deep_view.PROBE_NAMES[0])
        deep_view.draw(snap, deep_view.PROBE_NAMES.index(probe))
        if training and not snap.running:
            st.rerun(scope="app")  # it ended: the buttons change and the ticking stops

    with st.container(key="dmg-live"):
        tick()


with guard.section("The settings"):
    buttons(settings())
keep("dmg-probe", deep_view.PROBE_NAMES[0])
with guard.section("The live run"):
    live()
st.radio("Q contours at", deep_view.PROBE_NAMES, horizontal=True, key="dmg-probe")
st.caption(COMPILE_NOTE)
st.caption(
    "Curves: each point is the mean return of the episodes a seed finished in one chunk; the line is the mean over "
    "seeds, the band runs from the lowest seed to the highest; a dotted line marks each β change, from the chunk "
    "that first used it. Rollouts: the policy without exploration (SAC samples its tanh-Gaussian, TD3 acts by "
    "tanh(mean)) from x ~ N(0, 0.1²), one colour per seed; a goal's number counts the rollouts that ended there. "
    "Q contours: seed 0's min of its twin critics over the action square at the chosen state, with the policy's "
    "actions there as red dots (softqlearning's QFPolicyPlotter)."
)
