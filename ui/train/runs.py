"""The run table: one line per run of this session, its status and its controls, and the runs it
lists that no longer train here (continue them in place)."""

from __future__ import annotations

import streamlit as st

from rlinf.core.errors import UserError
from rlinf.live import ACTIVE, LiveRun, Snapshot
from rlinf.store import catalog
from rlinf.store.resume import CONTINUABLE
from rlinf.store.runstore import StoreError
from ui import icon_buttons, state
from ui.text import plain
from ui.train.form import DEFAULT_SPEED, throttle


def my_runs() -> list[LiveRun]:
    """The live runs this session lists (its own and those it views)."""
    mgr = state.manager()
    return [r for r in (mgr.get(i) for i in state.session_run_ids()) if r is not None]


def run_table(lives: list[LiveRun], snaps: list[Snapshot], names: dict[str, str]) -> None:
    """One line per run: what it is, its status and its buttons (icons). How far it is and how
    fast it goes are the live view's run lines (ui.live_feed), refreshed without a rerun. Each
    button is named for what it does to which run ("Pause run Q-learning", ui.icon_buttons)."""
    icon_buttons.style()
    for live, snap in zip(lives, snaps):
        # the icons' column holds all five on one line at 1400 px (at 1.8 the share icon wrapped)
        c = st.columns([3.6, 1.1, 2.6], vertical_alignment="center")
        c[0].text(f"{names[snap.run_id]} · {snap.config.env} · {snap.config.seeds} seeds\n{snap.run_id}")
        mine = state.controls(live.run_id)
        c[1].text(("stopping" if snap.stopping else snap.status) + ("" if mine else "\nread-only"))
        read_only = "" if mine else " (read-only here: another session started this run)"
        name = names[snap.run_id]
        with c[2].container(horizontal=True, gap="small", key=f"{icon_buttons.ROW}{live.run_id}"):
            if snap.status == "paused":
                icon_buttons.button(
                    st,
                    ":material/play_arrow:",
                    f"Resume run {name}",
                    key=f"resume-{live.run_id}",
                    on_click=control,
                    args=(live.run_id, "resume"),
                    help="Resume" + read_only,
                    disabled=not mine or snap.stopping,
                )
            else:
                icon_buttons.button(
                    st,
                    ":material/pause:",
                    f"Pause run {name}",
                    key=f"pause-{live.run_id}",
                    on_click=control,
                    args=(live.run_id, "pause"),
                    help="Pause" + read_only,
                    disabled=not mine or snap.status != "running" or snap.stopping,
                )
            icon_buttons.button(
                st,
                ":material/stop:",
                f"Stop run {name}",
                key=f"stop-{live.run_id}",
                on_click=control,
                args=(live.run_id, "stop"),
                help="Stop" + read_only,
                disabled=not mine or snap.status not in ACTIVE or snap.stopping,
            )
            if mine and snap.status in CONTINUABLE and snap.episodes_done < snap.config.episodes:
                icon_buttons.button(
                    st,
                    ":material/resume:",
                    f"Continue run {name}",
                    key=f"continue-{live.run_id}",
                    on_click=continue_run,
                    args=(live.run_id,),
                    help="Continue from where it stopped, at the speed set in New runs above",
                )
            icon_buttons.button(
                st,
                ":material/delete:",
                f"Remove run {name}",
                key=f"remove-{live.run_id}",
                on_click=remove,
                args=([live.run_id],),
                help="Remove from this page and stop it (it stays in the Run library)" if mine else read_only.strip(),
                disabled=not mine,  # a viewed run leaves this page when the link's ?run= does
            )
            share(live.run_id, name)
        if snap.error:
            st.error(plain(f"{names[snap.run_id]} failed: {snap.error}"))
        if snap.warning:
            st.warning(plain(f"{names[snap.run_id]}: {snap.warning}"))


def share(run_id: str, name: str) -> None:
    """A link that shows the run read-only to whoever opens it (it carries no capability)."""
    page = (st.context.url or "").split("?")[0]
    with icon_buttons.popover(st, ":material/share:", f"Share run {name}", help="Share a read-only link to this run"):
        st.caption("Anyone with this link sees the run, read-only; only this browser controls it.")
        st.code(f"{page}?run={run_id}", language=None)


def control(run_id: str, action: str) -> None:
    """Pause, resume or stop a run this session controls (a read-only run ignores the click)."""
    live = state.control(run_id)
    if live is not None:
        getattr(live, action)()


def remove(run_ids: list[str]) -> None:
    for run_id in run_ids:
        state.remove(run_id)


def stored_runs(live_ids: set[str]) -> int:
    """Runs this session lists that no longer train here (e.g. the server restarted): say what
    became of them and offer Continue right here. Returns how many were shown."""
    store, shown = state.store(), 0
    icon_buttons.style()
    for run_id in [i for i in state.session_run_ids() if i not in live_ids]:
        try:
            record = store.get_run(run_id)
        except (AttributeError, KeyError, StoreError):  # no store, or not in it
            continue
        shown += 1
        c = st.columns([5.4, 2.2, 1.4, 0.4], vertical_alignment="center")
        label = catalog.current_row(store, record)["label"] or run_id  # with its tweaks, as the library names it
        c[0].text(f"{label} · {record.env} · {run_id}")
        c[1].caption(f"{record.status} at episode {record.episodes_done} (not training on this server)")
        if record.status in CONTINUABLE:  # error too: from its last saved chunk
            icon_buttons.tail_button(
                c[2],
                "Continue",
                f"run {label}",
                key=f"continue-{run_id}",
                on_click=continue_run,
                args=(run_id,),
                icon=":material/play_arrow:",
                help="From its last saved chunk, at the speed set in New runs above (a run's speed is not stored)",
            )
        else:
            c[2].page_link("pages/library.py", label="Run library", icon=":material/folder_open:")
        icon_buttons.button(
            c[3].container(key=f"{icon_buttons.ROW}stored-{run_id}"),
            ":material/delete:",
            f"Remove run {label}",
            key=f"remove-{run_id}",
            on_click=remove,
            args=([run_id],),
            help="Remove from this page (it stays in the Run library)",
        )
    return shown


def continue_run(run_id: str) -> None:
    try:
        state.continue_run(run_id, throttle=throttle(st.session_state.get("speed", DEFAULT_SPEED)))
    except UserError as exc:
        st.session_state["error"] = str(exc)


def remove_all() -> None:
    """Every run this page lists, live or stored (stored_runs' rows), off the page at once; it
    asks first when that would stop runs still training."""
    listed = state.session_run_ids()
    if not listed:
        return
    own = any(state.owns(i) or state.manager().get(i) is None for i in listed)  # stored rows may go
    training = [i for i in listed if (live := state.control(i)) is not None and live.status in ACTIVE]
    if st.session_state.get("remove-all-ask") and training:
        st.warning(
            f"Remove every run from this page, and stop the {len(training)} still training? "
            "Each stays in the Run library."
        )
        row = st.container(horizontal=True)
        row.button(
            "Yes, stop and remove all", key="remove-all-yes", type="primary", on_click=_remove_all, args=(listed,)
        )
        row.button("Cancel", key="remove-all-no", on_click=st.session_state.pop, args=("remove-all-ask", None))
        return
    st.columns([5, 1])[1].button(
        "Remove all",
        key="remove-all",
        on_click=_ask_remove_all if training else _remove_all,
        args=() if training else (listed,),
        icon=":material/delete_sweep:",
        help="Remove every run from this page (and stop the ones it started); they stay in the Run library"
        if own
        else "Every run here is read-only: another browser started it",
        disabled=not own,
    )


def _ask_remove_all() -> None:
    st.session_state["remove-all-ask"] = True


def _remove_all(run_ids: list[str]) -> None:
    st.session_state.pop("remove-all-ask", None)
    remove(run_ids)
