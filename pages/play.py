"""Play the cliff: your episodes become demonstrations; how rational was that, and what did you want?"""

from __future__ import annotations

import streamlit as st

from rlinf.core.demos import MAX_EPISODE_STEPS, MAX_EPISODES, MAX_SET_STEPS, check, from_steps
from rlinf.core.errors import UserError
from rlinf.core.mdp import TabularMDP, compile_env
from rlinf.live import CapacityError
from rlinf.store.demos import (
    DEMO_COLUMNS,
    MAX_DEMO_STEPS,
    MAX_DEMOS,
    MAX_DEMOS_PER_OWNER,
    DemoStore,
    agent_demos,
    read_demos_csv,
)
from rlinf.study import irl, rationality
from rlinf.viz import human
from ui import demos, downloads, guard, identity, menu, play_grid, state
from ui.keep import keep
from ui.text import plain

ENV_NAMES = {"CliffWalking-v1": "deterministic", "CliffWalkingSlippery-v1": "slippery (1/3 as meant, 1/3 each side)"}
GAMMAS = (0.95, 0.99)
"""The fit is shown at the study's γ and at a longer horizon: β̂ depends on γ."""
NEW_SET = "a new set"
MAX_ACKED = 1000
"""Episode ids the session remembers as handled (the grid drops them from its outbox)."""
MAX_EPISODES_PER_MESSAGE = 5
"""Episodes one grid message may hand in (a player finishes one at a time; a crafted client
sending hundreds has the rest dropped, with a line saying so)."""
DEMO_ERRORS = (UserError,)
LIMITS = (
    f"Ceilings: an episode is cut at {MAX_EPISODE_STEPS} steps; a set keeps at most {MAX_EPISODES} episodes "
    f"and {MAX_SET_STEPS:,} steps; one browser keeps at most {MAX_DEMOS_PER_OWNER} sets; the server keeps at "
    f"most {MAX_DEMOS} sets and {MAX_DEMO_STEPS:,} steps in all."
)


def record(store: DemoStore, owner: str, mdp: TabularMDP, address: str | None) -> None:
    """The grid, and every episode it finished stored in the chosen set (a new one, made only
    once its first episode passes the checks, if none); at most MAX_EPISODES_PER_MESSAGE a message."""
    mine = [r for r in store.list_sets(owner) if r.env == mdp.env_id]
    chosen = st.selectbox(
        "Record into", [NEW_SET] + [r.demo_id for r in mine], key=f"play-into-{mdp.env_id}", format_func=str
    )
    acked = st.session_state.setdefault("play-acked", [])
    episodes = play_grid.play(
        human.play_model(mdp), max_steps=MAX_EPISODE_STEPS, acked=acked, key=f"play-grid-{mdp.env_id}"
    )
    fresh = [e for e in episodes if isinstance(e, dict) and str(e.get("id"))[:40] not in acked]
    for episode in fresh[:MAX_EPISODES_PER_MESSAGE]:
        acked.append(str(episode.get("id"))[:40])
        try:
            steps = from_steps(episode.get("steps"))
            if chosen == NEW_SET:
                chosen, number = store.start_set(owner, mdp, steps, address=address), 0
                st.session_state[f"play-pending-{mdp.env_id}"] = chosen
            else:
                number = store.append_episode(chosen, owner, mdp, steps, address=address)
            st.session_state["play-message"] = (False, f"Kept episode {number} in set {chosen}.")
        except DEMO_ERRORS as exc:
            st.session_state["play-message"] = (True, str(exc))
    if len(fresh) > MAX_EPISODES_PER_MESSAGE:
        acked.extend(str(e.get("id"))[:40] for e in fresh[MAX_EPISODES_PER_MESSAGE:])
        st.session_state["play-message"] = (
            True,
            f"{len(fresh)} episodes arrived at once; the first {MAX_EPISODES_PER_MESSAGE} were handled, "
            "the rest dropped",
        )
    del acked[:-MAX_ACKED]
    if fresh:
        st.rerun()  # the grid learns which episodes are handled; the set list shows the new one
    failed, message = st.session_state.get("play-message", (False, ""))
    if failed:
        st.error(plain(message))
    elif message:
        st.caption(plain(message))


def pending_choice(env_id: str) -> None:
    """A set created by the last episode becomes the chosen one (before its selectbox is drawn)."""
    pending = st.session_state.pop(f"play-pending-{env_id}", None)
    if pending:
        st.session_state[f"play-into-{env_id}"] = pending


def my_sets(store: DemoStore, owner: str, env_id: str, address: str | None) -> str | None:
    """The browser's sets of this world: a table, download, upload, delete; the one picked."""
    mine = [r for r in store.list_sets(owner) if r.env == env_id]
    if mine:
        st.dataframe(
            [{"set": r.demo_id, "episodes": r.episodes, "steps": r.steps} for r in mine],
            hide_index=True,
            key="play-sets",
        )
    picked = st.selectbox("Set to study", [r.demo_id for r in mine], key=f"play-study-{env_id}") if mine else None
    c1, c2 = st.columns(2)
    if picked:
        downloads.button(
            c1,
            "Download the set as CSV",
            downloads.table_csv(DEMO_COLUMNS, lambda: store.get(picked)[1].table()),
            rows=next(r.steps for r in mine if r.demo_id == picked),
            file_name=f"{picked}.csv",
            key="play-download",
        )
        if c2.button("Delete the set", key="play-delete"):
            try:
                store.delete(picked, owner)
                st.rerun()
            except DEMO_ERRORS as exc:
                st.error(plain(exc))
    upload = st.file_uploader("Add a demonstrations CSV as your set (checked against this world)", type="csv")
    if upload is not None and st.button("Import it", key="play-import"):
        try:
            mdp = compile_env(env_id)
            ids = store.import_sets(check(mdp, read_demos_csv(upload.getvalue())), env_id, owner, address=address)
            st.success(plain(f"Imported {', '.join(ids)}."))
        except DEMO_ERRORS as exc:
            st.error(plain(exc))
    return picked


def rational(store: DemoStore, mdp: TabularMDP, demo_id: str) -> None:
    """Both models fitted at each γ: the verdict, the profile, and a table."""
    record_, steps = store.get(demo_id)
    key = (demo_id, record_.steps)
    if st.button("Fit β and ε", key="play-fit", type="primary"):
        try:  # a fit trains (soft value iteration per β): it holds one of the session's slots
            with (
                state.slot("β and ε fit"),
                st.spinner("Soft value iteration on a grid of β (a few seconds the first time) ..."),
            ):
                st.session_state["play-fit-result"] = (key, [rationality.compare(mdp, steps, g) for g in GAMMAS])
        except CapacityError as exc:
            st.error(plain(exc))
            return
    kept = st.session_state.get("play-fit-result")
    if not kept or kept[0] != key:
        st.info("Press **Fit β and ε** to fit both models to the set.")
        return
    comparisons = kept[1]
    st.subheader(plain(comparisons[0].headline()))
    for c in comparisons:
        for line in c.verdict_lines():
            st.caption(plain(line))
    c = comparisons[0]
    s = c.soft
    st.plotly_chart(human.profile_figure(s.log_beta, s.profile, s.beta, s.beta_low, s.beta_high), key="play-profile")
    st.dataframe(
        [
            row
            for c in comparisons
            for row in (
                {
                    "γ": c.gamma,
                    "model": "soft-optimal π_β",
                    "fitted": f"β = {c.soft.beta:.4g} [{c.soft.beta_low:.4g}, {c.soft.beta_high:.4g}]",
                    "nats per step": f"{c.soft.loglik_per_step:.4f}",
                },
                *(
                    {
                        "γ": c.gamma,
                        "model": f"ε-greedy, ties {rule}",
                        "fitted": f"ε = {e.eps:.4g}",
                        "nats per step": f"{e.loglik_per_step:.4f}",
                    }
                    for rule, e in c.eps.items()
                ),
                {"γ": c.gamma, "model": "better model", "fitted": c.winner(), "nats per step": ""},
            )
        ],
        hide_index=True,
        key="play-fit-table",
    )
    with st.expander("How this is measured"):
        for line in rationality.CONVENTIONS_TEXT:
            st.caption(line)


def wanted(store: DemoStore, mdp: TabularMDP, demo_id: str | None) -> None:
    """Maximum causal entropy IRL on the set or on rollouts of a stored agent."""
    runs = state.store()
    agents = [r.run_id for r in runs.list_runs() if r.env == mdp.env_id] if runs is not None else []
    c1, c2, c3 = st.columns(3)
    sources = (["the set above"] if demo_id else []) + (["rollouts of a stored agent"] if agents else [])
    if not sources:
        st.info("Play some episodes (or train and keep an agent on this world) to recover a reward.")
        return
    source = c1.radio("Demonstrations", sources, key=keep("play-irl-source", sources[0]))
    features = c2.radio(
        "Reward features",
        irl.FEATURES,
        key=keep("play-irl-features", "cells"),
        format_func={"cells": "one per cell", "kinds": "cell kind (floor, cliff, goal)"}.get,
    )
    agent = c3.selectbox("Stored agent", agents, key="play-irl-agent") if source != "the set above" else None
    if st.button("Recover the reward", key="play-irl", type="primary"):
        try:
            with state.slot("IRL"), st.spinner("Gradient ascent with soft value iteration in the loop ..."):
                if agent is not None:
                    _, steps = agent_demos(runs, agent, episodes=100, max_steps=MAX_EPISODE_STEPS, seed=0)
                else:
                    steps = store.get(demo_id)[1]
                result = irl.fit(mdp, steps, features=features)
                fit = rationality.compare(mdp, steps, GAMMAS[0])
            identified = irl.entries(mdp, steps) > 0
            st.session_state["play-irl-result"] = (source, agent, demo_id, result, fit, identified)
        except (*DEMO_ERRORS, CapacityError) as exc:
            st.error(plain(exc))
    kept = st.session_state.get("play-irl-result")
    if not kept:
        return
    source, agent, kept_id, result, fit, identified = kept
    who = f"100 rollouts of {agent}" if agent else f"set {kept_id}"
    ended = "converged" if result.converged else "not converged"
    st.caption(
        plain(
            f"{who}, {result.n_steps} steps, features: {result.features}, γ = {result.gamma:g}, prior weight "
            f"{result.l2:g}: {result.iterations} ascent steps ({ended}). "
            f"Log-likelihood of the demonstrations: {result.loglik_per_step:.4f} nats per step under the recovered "
            f"reward, {fit.soft.loglik_per_step:.4f} under the true reward at its best β ({fit.soft.beta:.3g})."
        )
    )
    cols = st.columns(2)
    cols[0].plotly_chart(
        human.reward_figure(mdp, irl.true_cell_reward(mdp), title="True reward for entering a cell", unit="reward"),
        key="play-true-reward",
    )
    cols[1].plotly_chart(
        human.reward_figure(
            mdp,
            result.reward,
            title="Recovered reward (nats: β·r); blank: not identified",
            unit="nats",
            identified=identified,
        ),
        key="play-irl-reward",
    )
    cols = st.columns(2)
    cols[0].plotly_chart(
        human.policy_figure(mdp, result.q, title="The policy it implies: V and π"), key="play-irl-policy"
    )
    st.caption(
        "The reward is for the cell a move enters (a cliff cell's −100 though the agent lands on the start). "
        "Recovered rewards are in the policy's units (β times the reward), and cells the demonstrations never "
        "enter are held only by a Gaussian prior, so read signs and shapes where the play went, not magnitudes."
    )


menu.page(__file__)
st.title("Play the cliff")
st.caption(
    "The study's §3: 'human behavior is non-optimal and stochastic … good behavior is still the most likely'. "
    "Play episodes on the cliff with the arrow keys (click the grid first; on a phone, the arrow buttons): "
    "each finished episode (goal reached, cut, or ended by you) is kept as a demonstration, owned by this "
    "browser. Then measure how rational the play was under the soft-optimal model against ε-greedy, and "
    "which reward explains it."
)
st.caption(LIMITS)
store, problem = demos.store()
owner = identity.browser_id()
address = demos.keyed_address()
if store is None or owner is None:
    st.error(plain(problem or "this browser has no id yet: reload the page"))
else:
    env_id = st.radio(
        "World",
        list(ENV_NAMES),
        format_func=lambda w: f"{w}: {ENV_NAMES[w]}",
        horizontal=True,
        key=keep("play-world", "CliffWalking-v1"),
    )
    mdp = compile_env(env_id)
    picked = None
    with guard.section("The grid"):
        pending_choice(env_id)
        record(store, owner, mdp, address)
    with guard.section("Your demonstrations"):
        st.subheader("Your demonstrations")
        picked = my_sets(store, owner, env_id, address)
    st.subheader("How rational was that?")
    with guard.section("How rational was that?"):
        if picked:
            rational(store, mdp, picked)
        else:
            st.info("Play an episode first: its set appears above.")
    st.subheader("What did you want?")
    with guard.section("What did you want?"):
        wanted(store, mdp, picked)
