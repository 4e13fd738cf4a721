"""Memory ceilings: how much each large operation adds to a process's peak RSS.

    .venv/bin/python -m bench.memory            # a 10 M-row run (100 seeds x 100,000 episodes)
    .venv/bin/python -m bench.memory --seeds 10 # a quicker 1 M-row check

Builds a run store in a temporary directory: one run of ``--seeds`` x ``--episodes`` rows
(Q-learning on CliffWalking-v1, saved chunk by chunk as the dashboard saves it) and one run of
DOWNLOAD_MAX_ROWS rows (the largest selection the run library offers as a download). Each
operation then runs in a fresh child process, whose peak RSS is reset (``/proc/self/clear_refs``)
just before it, so the figure is what the operation itself adds over an idle process that has
rlinf loaded:

    export    runs export of the big run to a CSV file           (target <= 500 MB)
    overlay   the run library's overlay read of the big run      (target <= 500 MB)
    download  the library's download bytes of the capped run     (the file itself is held)
    import    runs import of the capped run's CSV (about 220 MB)  (target <= 500 MB)
    crafted   an import of a one-line 189 MB file (refused)       (target <= 500 MB)
    train     train --seeds S --episodes E --out, the big run      (History + one seed block)

Linux only (/proc).
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

TARGET_MB = 500
DOWNLOAD_RUN = "capped"
BIG_RUN = "big"


def _status_mb(field: str) -> float:
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith(field + ":"):
            return int(line.split()[1]) / 1024
    raise KeyError(field)


def child(what: str, db: str, work: str, seeds: int, episodes: int) -> None:
    """Run one operation with the peak RSS reset first; print JSON {added_mb, seconds, note}."""
    from rlinf import cli
    from rlinf.store import library
    from rlinf.store.export import TableFileError
    from rlinf.store.runstore import RunStore

    store = RunStore(db)
    store.list_runs()
    big = store.get_run(BIG_RUN)
    work_dir = Path(work)
    Path("/proc/self/clear_refs").write_text("5")  # peak RSS := current RSS
    base = _status_mb("VmRSS")
    t0 = time.perf_counter()
    note = ""
    if what == "export":
        library.export_runs(store, [BIG_RUN], work_dir / "export.csv")
        note = f"{(work_dir / 'export.csv').stat().st_size / 2**20:.0f} MiB written"
    elif what == "overlay":
        stride = library.overlay_stride([(big.episodes_done, int(big.config["seeds"]))])
        history = library.overlay_history(store, BIG_RUN, stride)
        note = f"{history.n_seeds} seeds x {history.n} points (bins of {stride} episodes)"
    elif what == "download":
        data = library.episodes_csv_file(store, [DOWNLOAD_RUN])
        note = f"{len(data.getbuffer()) / 2**20:.0f} MiB held for the download"
    elif what == "import":
        target = RunStore(work_dir / "imported.sqlite")
        path = work_dir / "capped.csv"
        library.import_csv(target, path)
        note = f"{path.stat().st_size / 2**20:.0f} MiB file, {target.get_run(DOWNLOAD_RUN).episodes_done} episodes/seed"
    elif what == "crafted":
        path = work_dir / "crafted.csv"
        try:
            library.import_csv(RunStore(work_dir / "crafted.sqlite"), path)
        except TableFileError as exc:
            note = f"{path.stat().st_size / 2**20:.0f} MiB file refused: {str(exc)[:60]}"
    elif what == "train":
        out = work_dir / "train.csv"
        cli.main(["train", "--seeds", str(seeds), "--episodes", str(episodes), "--out", str(out)])
        note = f"{out.stat().st_size / 2**20:.0f} MiB written"
    seconds = time.perf_counter() - t0
    print(json.dumps({"added_mb": _status_mb("VmHWM") - base, "seconds": seconds, "note": note}))


def prepare(db: Path, work: Path, seeds: int, episodes: int) -> None:
    """The big run, the capped run, its CSV and the crafted one-line file."""
    from rlinf.core.config import TrainConfig
    from rlinf.store import library
    from rlinf.store.export import EPISODE_COLUMNS
    from rlinf.store.runstore import RunStore
    from ui.state import DOWNLOAD_MAX_ROWS

    with RunStore(db) as store:
        library.train_and_save(TrainConfig(seeds=seeds, episodes=episodes), store, BIG_RUN)
        capped_seeds = max(1, DOWNLOAD_MAX_ROWS // episodes)
        library.train_and_save(TrainConfig(seeds=capped_seeds, episodes=episodes), store, DOWNLOAD_RUN)
        library.export_runs(store, [DOWNLOAD_RUN], work / "capped.csv")
    with (work / "crafted.csv").open("w") as f:  # a valid header, then one 189 MB line of fields
        f.write(",".join(EPISODE_COLUMNS) + "\n")
        for _ in range(189):
            f.write("x," * (2**19))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seeds", type=int, default=100)
    parser.add_argument("--episodes", type=int, default=100_000)
    parser.add_argument("--child", nargs=3, metavar=("WHAT", "DB", "WORK"), help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        child(*args.child, args.seeds, args.episodes)
        return
    with tempfile.TemporaryDirectory(prefix="rlinf-memory-") as tmp:
        work = Path(tmp)
        db = work / "runs.sqlite"
        t0 = time.perf_counter()
        prepare(db, work, args.seeds, args.episodes)
        print(
            f"store with a {args.seeds * args.episodes:,}-row run built in {time.perf_counter() - t0:.0f} s "
            f"({db.stat().st_size / 2**20:.0f} MiB)"
        )
        print(f"{'operation':<10} {'added peak RSS':>15} {'seconds':>8}  note")
        for what in ("export", "overlay", "download", "import", "crafted", "train"):
            proc = subprocess.run(
                [
                    sys.executable,
                    __file__,
                    "--seeds",
                    str(args.seeds),
                    "--episodes",
                    str(args.episodes),
                    "--child",
                    what,
                    str(db),
                    str(work),
                ],
                capture_output=True,
                text=True,
                check=False,
            )
            if proc.returncode != 0:
                print(f"{what:<10} failed: {proc.stderr.strip().splitlines()[-1:]}")
                continue
            r = json.loads(proc.stdout.strip().splitlines()[-1])
            flag = "" if r["added_mb"] <= TARGET_MB or what in ("download", "train") else f"  (target {TARGET_MB} MB)"
            print(f"{what:<10} {r['added_mb']:>12.0f} MB {r['seconds']:>8.1f}  {r['note']}{flag}")


if __name__ == "__main__":
    main()
