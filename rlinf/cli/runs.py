"""``rlinf runs ...``: list, show, export, import, delete and continue stored runs."""

from __future__ import annotations

import argparse
import sys

from rlinf.core.errors import UserError
from rlinf.store.runstore import RunStore


def add_runs(sub) -> None:
    p = sub.add_parser(
        "runs",
        help="the run store: list, show, export, delete or import stored runs",
        description="Runs kept in the run store: $RLINF_DB, else runs.sqlite in the per-user data directory.",
    )
    actions = p.add_subparsers(dest="action", required=True, metavar="ACTION")
    actions.add_parser("list", help="every stored run, oldest first").set_defaults(handler=_runs_list)
    show = actions.add_parser("show", help="a run's config, status, events and recent mean return")
    show.add_argument("run_id", metavar="ID")
    show.set_defaults(handler=_runs_show)
    export = actions.add_parser("export", help="write runs as one episodes CSV (and one Q-table CSV)")
    export.add_argument("run_ids", nargs="+", metavar="ID")
    export.add_argument("--out", required=True, help="episodes CSV to write")
    export.add_argument("--q-out", help="also write the runs' latest Q-tables here")
    export.set_defaults(handler=_runs_export)
    delete = actions.add_parser("delete", help="delete runs with all their rows")
    delete.add_argument("run_ids", nargs="+", metavar="ID")
    delete.set_defaults(handler=_runs_delete)
    imp = actions.add_parser("import", help="import the runs of an episodes CSV exported earlier")
    imp.add_argument("file", metavar="FILE")
    imp.set_defaults(handler=_runs_import)
    cont = actions.add_parser(
        "continue",
        help="train an interrupted, stopped or failed run to its end",
        description="Continue a stored run from its last saved chunk, saving chunk by "
        "chunk, exactly as if it had never stopped; Ctrl-C stops it (saved, "
        "continuable again).",
    )
    cont.add_argument("run_id", metavar="ID")
    cont.set_defaults(handler=_runs_continue)


def _runs_continue(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from rlinf.live import NotOwnerError, RunManager
    from rlinf.store import catalog

    try:
        live = RunManager(store=catalog.open_store(create=False)).continue_run(args.run_id)
    except NotOwnerError as exc:  # a live dashboard lists it as a browser's own: not ours to take over
        raise UserError(f"{exc}; continue it from that browser's Train page or Run library") from None
    total = live.config0.episodes
    bar = tqdm(
        total=total, initial=live.snapshot().episodes_done, unit="ep", file=sys.stderr, disable=not sys.stderr.isatty()
    )
    try:
        while live.alive:
            live.join(0.2)
            bar.update(live.snapshot().episodes_done - bar.n)  # a snapshot also keeps it from idling
    except KeyboardInterrupt:
        live.stop()
        live.join()
    bar.close()
    snap = live.snapshot()
    if snap.status == "error":
        print(f"rlinf runs continue: run {snap.run_id} failed: {snap.error}", file=sys.stderr)
        return 1
    if live.unsaved:  # never report saved what was not
        print(f"rlinf runs continue: run {snap.run_id}: {snap.warning}", file=sys.stderr)
        return 1
    print(f"{snap.run_id}: {snap.status} at {snap.episodes_done}/{total} episodes per seed; saved to the run store")
    return 0 if snap.status == "done" else 130


def _runs_list(args: argparse.Namespace) -> int:
    from rlinf.store import catalog

    path = RunStore.default_path()
    print(catalog.list_text(catalog.open_store(path)) if path.exists() else f"no runs in {path.absolute()}")
    return 0


def _runs_show(args: argparse.Namespace) -> int:
    from rlinf.store import catalog

    print(catalog.show_text(catalog.open_store(create=False), args.run_id))
    return 0


def _runs_export(args: argparse.Namespace) -> int:
    from rlinf.store import catalog, transfer

    transfer.export_runs(catalog.open_store(create=False), args.run_ids, args.out, args.q_out)
    also = f" and {args.q_out}" if args.q_out else ""
    print(f"wrote {len(set(args.run_ids))} run(s) to {args.out}{also}")
    return 0


def _runs_delete(args: argparse.Namespace) -> int:
    from rlinf.store import catalog

    print(f"deleted {catalog.delete_runs(catalog.open_store(create=False), args.run_ids)} run(s)")
    return 0


def _runs_import(args: argparse.Namespace) -> int:
    from rlinf.store import catalog, transfer

    run_ids = transfer.import_csv(catalog.open_store(), args.file)
    print(f"imported {len(run_ids)} run(s): {', '.join(run_ids)}")
    return 0
