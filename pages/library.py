"""Run library: every stored run; filter, sort, compare curves, rename, delete, export, import, continue."""

from __future__ import annotations

import streamlit as st

from rlinf.core.errors import UserError
from rlinf.core.ids import file_stem
from rlinf.live import ACTIVE
from rlinf.store import catalog, resume, transfer
from rlinf.store.downloads import parquet_file
from rlinf.store.export import Q_COLUMNS
from rlinf.store.runstore import STATUSES, RunRecord, RunStore, StoreError
from ui import downloads, guard, menu, state
from ui.keep import keep
from ui.library_view import name_of, overlay, run_table
from ui.text import plain

SORT_LABELS = {
    "created": "created",
    "label": "label",
    "env": "environment",
    "algo": "algorithm",
    "beta": "β",
    "episodes_done": "episodes done",
    "status": "status",
}
STOP_WAIT_S = 2.0
"""How long Stop waits for each run to end and be saved before the page redraws."""
USER_ERRORS = (UserError,)  # shown as st.error, never a traceback


def flash(message: str) -> None:
    """Show ``message`` as a success on the next rerun (actions rerun the page)."""
    st.session_state["lib-flash"] = message


def import_section(store: RunStore) -> None:
    """Upload an episodes CSV exported earlier: all its runs join the library, or none does
    (read straight from the upload in batches, so memory stays bounded)."""
    n = st.session_state.setdefault("lib-upload-n", 0)
    uploaded = st.file_uploader(
        "Episodes CSV exported earlier (python -m rlinf runs export, or a page's Download)",
        type="csv",
        key=f"lib-upload-{n}",
    )
    done = st.session_state.setdefault("lib-imported", {"rows": 0, "runs": 0})  # this session's imports so far
    st.caption(
        f"An import, and this session's imports together, may create at most {transfer.MAX_IMPORT_ROWS:,} rows "
        f"(RLINF_MAX_IMPORT_ROWS) and {transfer.MAX_IMPORT_RUNS:,} runs; all imported runs of the store at most "
        f"{transfer.MAX_IMPORTED_ROWS:,} rows (RLINF_MAX_IMPORTED_ROWS). This session has imported "
        f"{done['rows']:,} rows."
    )
    if st.button("Import", key="lib-import", disabled=uploaded is None) and uploaded is not None:
        try:
            run_ids = transfer.import_csv(
                store,
                uploaded,
                max_rows=transfer.MAX_IMPORT_ROWS - done["rows"],
                max_runs=transfer.MAX_IMPORT_RUNS - done["runs"],
            )
        except USER_ERRORS as exc:
            st.error(plain(f"Nothing was imported from {uploaded.name}: {exc}"))
            return
        records = [store.get_run(run_id) for run_id in run_ids]
        done["rows"] += sum(r.episodes_done * int(r.config["seeds"]) for r in records)
        done["runs"] += len(run_ids)
        flash(f"Imported {len(run_ids)} run(s) from {uploaded.name}: {', '.join(run_ids)}")
        st.session_state["lib-upload-n"] = n + 1  # a fresh, empty uploader
        st.rerun()


def filters(rows: list[dict]) -> list[dict]:
    """Text / status / env filter and a sort; returns the rows to show, in order."""
    c = st.columns([3, 2, 2, 2, 2], vertical_alignment="bottom")
    text = c[0].text_input(
        "Filter",
        key=keep("lib-filter", ""),
        placeholder="id, label, env, algorithm or changes",
        help="Matches a run's id, label, environment, algorithm or changes, in any case "
        "(status and environment have their own filters)",
    )
    statuses = c[1].multiselect("Status", STATUSES, key=keep("lib-status", []))
    envs = c[2].multiselect(
        "Environment",
        sorted({r["env"] for r in rows} | set(st.session_state.get("lib-env", []))),
        key=keep("lib-env", []),
    )
    key = c[3].selectbox("Sort by", list(SORT_LABELS), format_func=SORT_LABELS.get, key=keep("lib-sort", "created"))
    descending = c[4].toggle("Descending", key=keep("lib-desc", True))
    return catalog.sort_rows(catalog.filter_rows(rows, text, statuses, envs), key, descending)


def selection(shown: list[dict], records: dict[str, RunRecord], labels_now: dict[str, str]) -> list[str]:
    """Runs to act on; a run hidden by the filter stays selected, and so does a page change."""
    kept = [i for i in st.session_state[keep("lib-select", [])] if i in records]
    st.session_state["lib-select"] = kept
    options = list(dict.fromkeys([r["run_id"] for r in shown] + kept))
    return st.multiselect(
        "Selected runs",
        options,
        key="lib-select",
        format_func=lambda i: name_of(i, labels_now),
        placeholder="pick runs to compare, export, rename, delete or continue",
    )


def export_buttons(store: RunStore, chosen: list[RunRecord]) -> None:
    """Downloads built on click, a batch of rows at a time, under the one download cap
    (:mod:`ui.downloads`); larger selections are exported on the server with the CLI."""
    ids = [r.run_id for r in chosen]
    rows = sum(r.episodes_done * int(r.config["seeds"]) for r in chosen)
    c1, c2, c3 = st.columns(3)
    downloads.button(
        c1,
        f"Download episodes CSV ({len(ids)} run(s))",
        downloads.stored_episodes(store, ids, rows),
        rows=rows,
        file_name=f"{file_stem(ids)}-episodes.csv",
        key="lib-dl-episodes",
    )
    no_q = [r.run_id for r in chosen if r.status == "imported" or r.episodes_done == 0]
    downloads.button(
        c2,
        "Download Q-table CSV",
        downloads.table_csv(Q_COLUMNS, lambda: transfer.q_tables(store, ids)),
        rows=None,  # seeds x states x actions: counted when built
        file_name=f"{file_stem(ids)}-qtable.csv",
        key="lib-dl-q",
        disabled=bool(no_q),
        why="Imported runs and runs without a saved chunk have no Q-table",
    )
    downloads.button(
        c3,
        "Download episodes Parquet",
        downloads.stored_episodes(store, ids, rows, parquet_file),
        rows=rows,
        file_name=f"{file_stem(ids)}-episodes.parquet",
        mime=downloads.PARQUET,
        key="lib-dl-parquet",
    )


def rename(store: RunStore, chosen: list[RunRecord], labels_now: dict[str, str]) -> None:
    c1, c2, c3 = st.columns([2, 3, 1], vertical_alignment="bottom")
    by_id = {r.run_id: r for r in chosen}
    run_id = c1.selectbox("Run", list(by_id), format_func=lambda i: name_of(i, labels_now), key="lib-rename-run")
    label = c2.text_input("Label", by_id[run_id].label, key=f"lib-label-{run_id}", max_chars=200)
    if c3.button("Rename", key="lib-rename"):
        if state.manager().get(run_id) is not None and not state.controls(run_id):
            st.error(f"{run_id} belongs to the session that started it on this server: only it can rename the run")
            return
        try:
            catalog.rename_run(store, run_id, label)
        except USER_ERRORS as exc:
            st.error(plain(exc))
            return
        if (live := state.manager().get(run_id)) is not None:  # training here: its page shows it too
            live.rename(store.get_run(run_id).label)
        flash(f"Renamed {run_id} to {label.strip()!r}." if label.strip() else f"Cleared the label of {run_id}.")
        st.rerun()


def delete(store: RunStore, chosen: list[RunRecord]) -> None:
    """Delete asks first; the confirmation names exactly the runs that will go."""
    pending = st.session_state.get("lib-delete")
    if pending is None:
        if st.button(f"Delete {len(chosen)} run(s)…", key="lib-delete-ask"):
            st.session_state["lib-delete"] = [r.run_id for r in chosen]
            st.rerun()
        return
    st.warning(
        plain(f"Delete {len(pending)} run(s) with all their episodes? This cannot be undone: " + ", ".join(pending))
    )
    row = st.container(horizontal=True)
    if row.button("Yes, delete", type="primary", key="lib-delete-yes"):
        del st.session_state["lib-delete"]
        try:
            n = catalog.delete_runs(store, pending)
        except USER_ERRORS as exc:
            st.error(plain(f"Nothing was deleted: {exc}"))
            return
        flash(f"Deleted {n} run(s).")
        st.rerun()
    if row.button("Cancel", key="lib-delete-no"):
        del st.session_state["lib-delete"]
        st.rerun()


def continue_runs(chosen: list[RunRecord]) -> None:
    """Continue interrupted, stopped or failed runs from their last saved chunk (they become this
    browser's own), then watch them train on the Train page, which lists them."""
    todo = [r.run_id for r in chosen if r.status in resume.CONTINUABLE]
    if not st.button(
        f"Continue {len(todo)} interrupted/stopped/failed run(s)",
        key="lib-continue",
        disabled=not todo,
        help="trains each from its last saved chunk to its planned episodes",
    ):
        return
    started, errors = [], []
    for run_id in todo:
        try:
            started.append(state.continue_run(run_id).run_id)
        except USER_ERRORS as exc:
            errors.append(str(exc))
    if not errors:
        st.switch_page("app.py")
    for error in errors:
        st.error(plain(error))
    if started:
        st.page_link("app.py", label=f"Watch {len(started)} continued run(s) train", icon="🏃")


def stop_runs(chosen: list[RunRecord]) -> None:
    """Stop the selected runs this browser trains (from any tab or page); others' are read-only."""
    mine = [live for r in chosen if (live := state.control(r.run_id)) is not None and live.status in ACTIVE]
    if st.button(
        f"Stop {len(mine)} of this browser's training run(s)",
        key="lib-stop",
        disabled=not mine,
        help="runs another browser trains are read-only here" if not mine else "each keeps what it learned",
    ):
        for live in mine:
            live.stop()
        for live in mine:  # a stop ends within ~1,000 steps: then the table and Continue show it
            live.join(STOP_WAIT_S)
        flash(f"Asked {len(mine)} run(s) to stop: {', '.join(live.run_id for live in mine)}.")
        st.rerun()


def page() -> None:
    st.title("Run library")
    st.caption(
        "Every run trained with the run store on (the dashboard, or `python -m rlinf train --save`) "
        "and every imported CSV. Runs a killed server or process left unfinished are marked "
        "interrupted and can be continued."
    )
    if problem := state.store_problem():
        st.error(plain(f"The run store could not be opened, so no runs can be listed: {problem}"))
        return
    store = state.store()
    if message := st.session_state.pop("lib-flash", None):
        st.success(plain(message))
    with st.expander("Import a CSV"), guard.section("Import"):
        import_section(store)
    records = {r.run_id: r for r in store.list_runs()}
    if not records:
        st.info(
            "No stored runs yet: train on the Train page, run `python -m rlinf train ... --save`, "
            "or import a CSV above."
        )
        return
    every = [catalog.current_row(store, r) for r in records.values()]
    labels_now = {r["run_id"]: r["label"] for r in every}
    rows = every
    with guard.section("The run table"):
        rows = filters(every)
        read_only = " (read-only: listing, overlays and downloads only)" if store.read_only else ""
        st.caption(plain(f"{len(rows)} of {len(records)} run(s) shown · store {store.path}{read_only}"))
        run_table(rows)
    chosen = [records[i] for i in selection(rows, records, labels_now)]
    if not chosen:
        return
    with guard.section("The curves"):
        overlay(store, chosen, labels_now)
    with guard.section("The downloads"):
        export_buttons(store, chosen)
    with st.expander("Rename"), guard.section("Rename"):
        rename(store, chosen, labels_now)
    c1, c2, c3 = st.columns(3)
    with c1, guard.section("Stop"):
        stop_runs(chosen)
    with c2, guard.section("Continue"):
        continue_runs(chosen)
    with c3, guard.section("Delete"):
        delete(store, chosen)


menu.page(__file__)
try:
    page()
except StoreError as exc:  # e.g. the file was removed or stays locked: say so, lose nothing
    st.error(plain(exc))
