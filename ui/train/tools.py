"""The Train page's tools on one run: edit its world while it learns, watch an episode of its
policy, and check it against the exact solution of its world."""

from __future__ import annotations

import streamlit as st

from rlinf.core.envs import EDIT_KINDS, CellEdit
from rlinf.core.errors import UserError
from rlinf.core.params import Range
from rlinf.core.policy import policy_without_exploration, softmax_policy
from rlinf.core.rollout import ending, play
from rlinf.live import LiveRun, Snapshot
from rlinf.viz import figures
from rlinf.viz.exact_check import exact_check
from ui import grid_charts, number_fields, widgets
from ui.keep import keep
from ui.text import plain

REWARD = Range(-1e6, 1e6, shown="[-1e6, 1e6]")
"""A reward edit's values: any reward a cell could sensibly pay (the world's own are -100..0)."""


def pick(items: list, key: str, names: dict[str, str], where=st):
    """A run (or snapshot) chosen by id and shown by its current label."""
    by_id = {item.run_id: item for item in items}
    return by_id[widgets.pick_run(where, "Run", list(by_id), names, key)]


def edit_grid(lives: list[LiveRun], names: dict[str, str]) -> None:
    """Change a cell of a running run's world: the agent re-routes, the exact solvers see it too."""
    if not lives:
        st.info("Only runs this session started can be edited; the others here are read-only.")
        return
    live = pick(lives, "edit-run", names)
    snap = live.snapshot()
    if snap.mdp.grid is None:
        st.info("This env is not a grid world.")
        return
    rows, cols = snap.mdp.grid.shape
    c1, c2, c3, c4 = st.columns(4)
    row = number_fields.field(c1, "Row", "edit-row", 2, f"0..{rows - 1}")
    col = number_fields.field(c2, "Column", "edit-col", 6, f"0..{cols - 1}")
    kind = c3.selectbox("Make it", EDIT_KINDS, key=keep("edit-kind", "cliff"))
    reward = number_fields.field(c4, "Reward (kind = reward)", "edit-reward", -10, REWARD.text)
    if st.button("Apply edit", key="edit-apply"):
        try:
            row, col = number_fields.whole("row", row, 0, rows - 1), number_fields.whole("column", col, 0, cols - 1)
            got = number_fields.number("reward", reward, REWARD) if kind == "reward" else None
            edit = CellEdit(row * cols + col, kind, got)
            revision = live.edit_cell(edit)
            when = "when the run resumes" if live.snapshot().status == "paused" else "from the next chunk"
            st.success(f"Cell ({row:g}, {col:g}) becomes {edit.said()} {when} (world revision {revision}).")
        except UserError as exc:
            st.error(plain(exc))


def watch(snaps: list[Snapshot], names: dict[str, str]) -> None:
    """Play one episode of a learned policy over its V heatmap, step by step, in the browser."""
    c1, c2, c3, c4 = st.columns(4)
    snap = pick(snaps, "watch-run", names, c1)
    if snap.mdp.grid is None:
        st.info("Watching needs a grid world.")
        return
    seeds = snap.config.seed_list
    train_seed = c2.selectbox("Q-table of training seed", seeds, key="watch-train-seed")
    kind = c3.radio("Policy", ("greedy", "softmax"), horizontal=True, key=keep("watch-kind", "greedy"))
    episode_seed = number_fields.field(c4, "Episode seed", "watch-seed", 0, "0..10,000")
    try:
        episode_seed = number_fields.whole("episode seed", episode_seed, 0, 10_000)
    except UserError as exc:
        st.error(plain(exc))
        return
    q = snap.q[seeds.index(train_seed)]
    pic = figures.agent_picture(snap.mdp, q, snap.visits_total, soft=snap.config.uses_beta, beta=snap.hyper.beta)
    # greedy as the run itself breaks ties
    pi = softmax_policy(q) if kind == "softmax" else policy_without_exploration(q, soft=False, ties=snap.config.ties)
    episode = play(snap.mdp, pi, seed=int(episode_seed), max_steps=300)
    base = figures.value_figure(snap.mdp, pic, title="", numbers=False)
    end = ending(snap.mdp, episode, cap=300)
    title = (
        f"{names[snap.run_id]}, Q of training seed {train_seed}, {kind} policy, episode seed "
        f"{episode_seed:g}: return {episode.total_return:g} in {len(episode.actions)} steps, {end}"
    )
    grid_charts.show(figures.episode_animation(snap.mdp, base, episode.states, title=title), "watch-fig")


def exact(snaps: list[Snapshot], names: dict[str, str]) -> None:
    """The learner beside the exact solution of its (possibly edited) world, solved with the
    run's own conventions (as printed or corrected); the other convention's gap is said too."""
    snap = pick(snaps, "exact-run", names)
    printed = snap.config.as_printed
    try:
        check = exact_check(
            snap.mdp,
            snap.q_mean,
            snap.visits_total,
            soft=snap.config.uses_beta,
            beta=snap.hyper.beta,
            gamma=snap.hyper.gamma,
            as_printed=printed,
            ties=snap.config.ties,
            cap=snap.hyper.max_steps,
        )
    except UserError as exc:
        st.error(plain(exc))
        return
    st.caption(check.caption)
    zr = figures.shared_range([check.learned, check.exact], "v")
    for pic, title, key in (
        (check.learned, "learned (mean Q over seeds)", "exact-learned"),
        (check.exact, f"exact ({check.method}{', as printed' if printed else ''})", "exact-exact"),
    ):
        grid_charts.show(figures.value_figure(snap.mdp, pic, title=title, zrange=zr), key)
