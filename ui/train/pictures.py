"""The grid pictures of the runs the user picks: V and π arrows, Q triangles or state visits,
refreshed less often than the curves (each title says the episode it shows)."""

from __future__ import annotations

import streamlit as st

from rlinf.live import Snapshot
from rlinf.viz import figures
from ui import colors, live_figures, shared_figures, state, widgets
from ui.keep import keep
from ui.live_feed import labelled
from ui.train.runs import my_runs

PICTURE_LIMIT = 4
# Runs that get grid pictures by default (the user can pick others).
PICTURES = {"v": "V(s) and π(a|s) arrows", "q": "Q(s, a) triangles", "visits": "state visits"}
TABLE_PICTURES = {"v": "Q(s, a) table (states × actions)", "visits": "state visits"}
# Worlds without a grid (Taxi) get a states × actions table instead of grid pictures.
MIXED_PICTURES = {"v": "V(s) and π(a|s) arrows (a Q(s, a) table for a world without a grid)", "visits": "state visits"}


def picture_options(snaps: list[Snapshot], names: dict[str, str]) -> dict:
    """Which runs get pictures and how they are drawn; drawn outside the polling fragment."""
    ids = [s.run_id for s in snaps]
    chosen = widgets.pick_runs(st, "Pictures of", ids, names, "pic-runs", limit=PICTURE_LIMIT)
    if len(ids) > len(chosen):
        st.caption(f"Pictures of {len(chosen)} of {len(ids)} runs: add others in 'Pictures of'.")
    grids = {s.mdp.grid is not None for s in snaps if s.run_id in chosen}
    kinds = PICTURES if grids == {True} else TABLE_PICTURES if grids == {False} else MIXED_PICTURES
    c = st.columns(4)
    kind = c[0].radio("Picture", tuple(kinds), format_func=kinds.get, key=keep("pic-kind", "v"))
    kind = kind if kind in kinds else "v"
    seed = c[1].selectbox("Q-table of", ("mean over seeds", "first seed"), key=keep("pic-seed", "mean over seeds"))
    scale = c[2].radio(
        "Colour scale",
        ("shared", "one per picture"),
        key=keep("pic-scale", "shared"),
        help="Shared: compare runs on one scale. One per picture: a run with a "
        "very different range does not wash the others out.",
    )
    numbers = c[3].toggle("Numbers in cells", key=keep("pic-numbers", True))
    path = c[3].toggle("Greedy path", key=keep("pic-path", False))
    return dict(ids=chosen, kind=kind, label=kinds[kind], seed=seed, scale=scale, numbers=numbers, path=path)


def pictures() -> None:
    """The chosen runs' grid pictures, refreshed less often than the curves."""
    opts = st.session_state.get("pic-opts")
    if not opts or not opts["ids"]:
        return
    mgr = state.manager()
    snaps = [r.snapshot() for r in (mgr.get(i) for i in opts["ids"]) if r is not None]
    if not snaps:
        return
    everyone = [r.snapshot() for r in my_runs()]
    names, palette = labelled(everyone), colors.run_colors([s.run_id for s in everyone])
    pics = [agent_picture(s, opts["seed"]) for s in snaps]
    shared = figures.picture_range(pics, opts["kind"]) if opts["scale"] == "shared" else None
    if any(s.config.uses_beta for s in snaps):
        st.caption(
            "Soft agents are drawn in reward units (Q/β, V = log Σ exp Q / β), so hard and soft "
            "agents share one colour scale; arrows are π(a|s) (greedy with ties split — to the first "
            "action for runs as printed, as the study's code breaks them — or softmax)."
        )
    charts = []
    for s, pic in zip(snaps, pics):
        zr = shared or figures.picture_range([pic], opts["kind"])
        name, color = names.get(s.run_id, s.label), palette.get(s.run_id)
        name = f"{name} · episode {s.episodes_done}"  # pictures refresh every few seconds: say when
        key = (
            s.run_id,
            s.episodes_done,
            s.world_rev,
            s.hyper.beta,
            opts["kind"],
            opts["label"],
            opts["seed"],
            opts["numbers"],
            opts["path"],
            tuple(zr),
            name,
            color,
        )
        charts.append(
            shared_figures.figure(key, lambda s=s, p=pic, z=zr, n=name, c=color: picture_json(opts, s, p, z, n, c))
        )
    live_figures.show(charts, key=f"pictures-{opts['kind']}", title=f"Pictures: {opts['label']}")


def agent_picture(s: Snapshot, seed: str) -> figures.AgentPicture:
    q = s.q_mean if seed == "mean over seeds" else s.q[0]
    return figures.agent_picture(
        s.mdp, q, s.visits_total, soft=s.config.uses_beta, beta=s.hyper.beta, ties=s.config.ties
    )


def picture_json(opts: dict, s: Snapshot, pic: figures.AgentPicture, zrange, name: str, color: str | None) -> str:
    how = dict(zrange=zrange, numbers=opts["numbers"], path=opts["path"], title=name, title_color=color)
    return live_figures.figure_json(figures.picture(opts["kind"], s.mdp, pic, **how), name=f"{opts['label']} of {name}")
