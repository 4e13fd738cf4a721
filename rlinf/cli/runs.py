"""``rlinf runs ...``: list, show, export, import, delete, continue and stop stored runs."""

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
    stop = actions.add_parser(
        "stop",
        help="stop runs training in a running dashboard (the operator's control)",
        description="Ask the dashboard that trains these runs (through the run store) to stop them; it "
        "does within a second, saving what they learned (continuable later).",
    )
    stop.add_argument("run_ids", nargs="*", default=[], metavar="ID")
    stop.add_argument("--all", action="store_true", help="every run training in a live dashboard (no IDs then)")
    stop.add_argument("--wait", type=float, default=5.0, help="seconds to wait for them to stop (default 5)")
    stop.set_defaults(handler=_runs_stop)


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

    path = RunStore.default_path()
    existed = path.exists()
    store = catalog.open_store(path)
    try:
        run_ids = transfer.import_csv(store, args.file)
    except BaseException:
        if not existed:  # a refused import leaves no empty store behind
            store.close()
            for leftover in (path, *(path.with_name(path.name + end) for end in ("-wal", "-shm", "-journal"))):
                leftover.unlink(missing_ok=True)
        raise
    print(f"imported {len(run_ids)} run(s): {', '.join(run_ids)}")
    return 0


def _runs_stop(args: argparse.Namespace) -> int:
    from rlinf.core.errors import BadValue
    from rlinf.store import catalog
    from rlinf.store.stop_runs import stop_runs

    if not (0 <= args.wait <= 600):
        raise BadValue(f"--wait must be in 0..600 seconds, got {args.wait:g}")
    if args.all == bool(args.run_ids):
        raise BadValue("name the runs to stop, or --all")
    stopped, left = stop_runs(catalog.open_store(create=False), None if args.all else args.run_ids, args.wait)
    if not stopped and not left:
        print("no run is training in a live dashboard")
        return 0
    if stopped:
        print(f"stopped {len(stopped)} run(s): {', '.join(stopped)}")
    if left:
        print(f"rlinf runs stop: not stopped within {args.wait:g} s: {', '.join(left)}", file=sys.stderr)
        return 1
    return 0
