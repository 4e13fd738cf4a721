"""The study's claim beside what the preset's runs measured here (Fig. 3.4 / Fig. 3.5), in its
own fragment, refreshed every few seconds while those runs train: the caption states the
episodes it averages, so it must not lag the run lines by the run table's 30 s."""

from __future__ import annotations

import streamlit as st

from rlinf.live import ACTIVE, CapacityError, LiveRun, Snapshot
from rlinf.study.presets import CLAIMS, TailStat, both_modes_caption, tail_summary, with_uncapped
from ui import guard
from ui.live_feed import labelled
from ui.text import plain
from ui.train.runs import my_runs
from ui.train_now import train_now

EVERY_S = 3.0
"""The captions' refresh while a preset's runs train (stretched with the server's load)."""


def training(lives: list[LiveRun]) -> bool:
    """Whether a run of a preset trains (the captions then refresh)."""
    return any(r.preset and r.status in ACTIVE for r in lives)


def captions() -> None:
    """The presets' captions for the runs this page lists now."""
    lives = my_runs()
    snaps = [r.snapshot() for r in lives]
    with guard.section("The study's caption"):
        preset_captions(snaps, labelled(snaps), {r.run_id: r.preset for r in lives if r.preset})


def preset_captions(snaps: list[Snapshot], names: dict[str, str], of: dict[str, str]) -> None:
    """What the study reports beside what *its* runs measured (last 100 episodes, over seeds);
    ``of``: run id -> the preset that started it (kept with the run: it survives a reload)."""
    for name, claim in CLAIMS.items():
        mine = [s for s in snaps if of.get(s.run_id) == name and s.history.n > 0]
        if not mine:
            continue
        parts = [
            f"{plain(names[s.run_id])}: "
            + tail_summary(s.history, planned=s.config.episodes, training=s.status in ACTIVE)
            for s in mine
        ]
        still = " (still training)" if any(s.status in ACTIVE for s in mine) else ""
        st.caption(
            f"{name}: {claim} Its runs here measured{still}, as mean return of the last 100 "
            f"episodes (mean ± std over seeds): " + "; ".join(parts) + "."
        )
        if st.button(f"Measure {name} in both modes (30 seeds, about 20 s)", key=f"both-{name}"):
            try:
                st.session_state.setdefault("both-modes", {})[name] = both_modes(name)
            except CapacityError as exc:
                st.error(plain(str(exc)))
        if stats := st.session_state.get("both-modes", {}).get(name):
            st.caption(both_modes_caption(name, stats))


@st.cache_resource
def _measured() -> dict[str, list[TailStat]]:
    """Each preset measured in both modes: the same for every session, computed once per server."""
    return {}


def both_modes(name: str) -> list[TailStat]:
    """The preset in both modes over 30 seeds (and the corrected one uncapped where its cap cut),
    trained under a progress bar the first time (ui.train_now), then from the server's cache."""
    measured = _measured()
    if name not in measured:

        def says(done: int, total: int) -> str:
            return f"Training 30 seeds of each agent of {name} in both modes: {done} of {total} trainings"

        measured[name] = train_now(
            "both modes", lambda cancel, on_progress: with_uncapped(name, seeds=30, on_progress=on_progress), says, 4
        )
    return measured[name]
