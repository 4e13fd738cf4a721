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
    trainpage the Train page's episodes download of a live run of the cap's rows, as Streamlit
              serves it (the file read back whole), and a click over the cap (refused)
                                                                   (target <= 500 MB)
    sweep     the β-sweep page's sweep: hard Q and soft Q at β 10 and 100, S seeds x E episodes
              each (only each seed's tail is kept)                 (target <= 500 MB)
    multigoal the multi-goal page: 300 seeds x 20,000 rollouts and what its page runs draw (the
              12 M-row rollouts CSV is over the cap: never built), its per-seed CSV, then a click
              on the rollouts CSV of a run at the cap (50 seeds: 2 M rows, sampled again from
              the rollouts' seed) as Streamlit serves it (read back whole)
                                                                   (target <= 500 MB)
    parquet   an import of a 1.3 MB Parquet file of 3 M rows (refused at the import row cap,
              before writing)                                      (target <= 500 MB)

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
ROOT = Path(__file__).resolve().parents[1]


def _status_mb(field: str) -> float:
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith(field + ":"):
            return int(line.split()[1]) / 1024
    raise KeyError(field)


def child(what: str, db: str, work: str, seeds: int, episodes: int) -> None:
    """Run one operation with the peak RSS reset first; print JSON {added_mb, seconds, note}."""
    from rlinf import cli
    from rlinf.store import catalog, transfer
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
        transfer.export_runs(store, [BIG_RUN], work_dir / "export.csv")
        note = f"{(work_dir / 'export.csv').stat().st_size / 2**20:.0f} MiB written"
    elif what == "overlay":
        stride = catalog.overlay_stride([(big.episodes_done, int(big.config["seeds"]))])
        history = catalog.overlay_history(store, BIG_RUN, stride)
        note = f"{history.n_seeds} seeds x {history.n} points (bins of {stride} episodes)"
    elif what == "download":
        data = transfer.episodes_csv_file(store, [DOWNLOAD_RUN])
        note = f"{len(data.getbuffer()) / 2**20:.0f} MiB held for the download"
    elif what == "import":
        target = RunStore(work_dir / "imported.sqlite")
        path = work_dir / "capped.csv"
        transfer.import_csv(target, path)
        note = f"{path.stat().st_size / 2**20:.0f} MiB file, {target.get_run(DOWNLOAD_RUN).episodes_done} episodes/seed"
    elif what == "crafted":
        path = work_dir / "crafted.csv"
        try:
            transfer.import_csv(RunStore(work_dir / "crafted.sqlite"), path)
        except TableFileError as exc:
            note = f"{path.stat().st_size / 2**20:.0f} MiB file refused: {str(exc)[:60]}"
    elif what == "trainpage":
        from rlinf.core.config import TrainConfig
        from rlinf.live import RunManager
        from rlinf.store import downloads as files
        from ui import downloads

        manager = RunManager(max_active=2)
        seeds = max(1, files.MAX_ROWS // episodes)
        lives = [
            manager.start(TrainConfig(seeds=seeds, episodes=episodes)),
            manager.start(TrainConfig(episodes=episodes, seeds=1)),
        ]
        for live in lives:
            live.join()
        Path("/proc/self/clear_refs").write_text("5")
        base = _status_mb("VmRSS")
        t0 = time.perf_counter()
        served = downloads.live_episodes(lives[:1])().read()  # what Streamlit holds while it serves the file
        try:
            downloads.live_episodes(lives)()
            refused = "not refused"
        except files.DownloadTooLarge:
            refused = "refused"
        over = seeds * episodes + episodes
        note = f"{len(served) / 2**20:.0f} MiB served ({seeds * episodes:,} rows); a click on {over:,} rows {refused}"
    elif what == "sweep":
        from rlinf.study.sweep import beta_sweep

        result = beta_sweep("CliffWalking-v1", [10.0, 100.0], seeds=seeds, episodes=episodes)
        note = f"3 configurations x {seeds * episodes:,} seed-episodes; {result.final['return'].size} finals kept"
    elif what == "multigoal":
        from rlinf.study.goals import GOALS_COLUMNS, SEED_COLUMNS, goals_experiment
        from rlinf.study.multigoal import AGENTS, MultiGoalConfig
        from ui import downloads

        config = MultiGoalConfig(seeds=300, n_rollouts=20_000)
        result = goals_experiment(config)
        result.summary(), result.verdict(), [result.counts(a) for a in AGENTS]  # what a page run draws
        rows = len(AGENTS) * config.seeds * config.n_rollouts  # what a page run counts; over the cap: never built
        assert rows > downloads.files.MAX_ROWS
        per_seed = downloads.table_csv(SEED_COLUMNS, result.seed_table)().read()  # one click on the small CSV
        at_cap = MultiGoalConfig(seeds=downloads.files.MAX_ROWS // (len(AGENTS) * config.n_rollouts), n_rollouts=20_000)
        served = downloads.table_csv(GOALS_COLUMNS, goals_experiment(at_cap).table)().read()  # as Streamlit holds it
        note = (
            f"{rows:,}-row rollouts CSV over the cap, never built; per-seed CSV {len(per_seed):,} bytes; "
            f"a {at_cap.seeds}-seed run's rollouts CSV at the cap {len(served) / 2**20:.0f} MiB on click"
        )
    elif what == "parquet":
        path = work_dir / "rows.parquet"
        target = RunStore(work_dir / "parquet.sqlite")
        try:
            transfer.import_csv(target, path)
            note = "imported (not refused)"
        except TableFileError as exc:
            store_mb = Path(target.path).stat().st_size / 2**20
            note = f"{path.stat().st_size / 2**20:.1f} MiB file refused: {str(exc)[:50]}; store {store_mb:.1f} MiB"
    elif what == "train":
        out = work_dir / "train.csv"
        cli.main(["train", "--seeds", str(seeds), "--episodes", str(episodes), "--out", str(out)])
        note = f"{out.stat().st_size / 2**20:.0f} MiB written"
    seconds = time.perf_counter() - t0
    print(json.dumps({"added_mb": _status_mb("VmHWM") - base, "seconds": seconds, "note": note}))


def prepare(db: Path, work: Path, seeds: int, episodes: int) -> None:
    """The big run, the capped run, its CSV and the crafted one-line file."""
    from harness.crafted import row_heavy_parquet
    from rlinf.core.config import TrainConfig
    from rlinf.store import saving, transfer
    from rlinf.store.downloads import MAX_ROWS
    from rlinf.store.export import EPISODE_COLUMNS
    from rlinf.store.runstore import RunStore

    with RunStore(db) as store:
        saving.train_and_save(TrainConfig(seeds=seeds, episodes=episodes), store, BIG_RUN)
        capped_seeds = max(1, MAX_ROWS // episodes)
        saving.train_and_save(TrainConfig(seeds=capped_seeds, episodes=episodes), store, DOWNLOAD_RUN)
        transfer.export_runs(store, [DOWNLOAD_RUN], work / "capped.csv")
    with (work / "crafted.csv").open("w") as f:  # a valid header, then one 189 MB line of fields
        f.write(",".join(EPISODE_COLUMNS) + "\n")
        for _ in range(189):
            f.write("x," * (2**19))
    row_heavy_parquet(work / "rows.parquet")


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
        for what in (
            "export",
            "overlay",
            "download",
            "import",
            "crafted",
            "train",
            "trainpage",
            "sweep",
            "multigoal",
            "parquet",
        ):
            proc = subprocess.run(
                [  # -m from the checkout's root: the child imports this checkout's rlinf and ui, not the installed one
                    sys.executable,
                    "-m",
                    "bench.memory",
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
                cwd=ROOT,
            )
            if proc.returncode != 0:
                print(f"{what:<10} failed: {proc.stderr.strip().splitlines()[-1:]}")
                continue
            r = json.loads(proc.stdout.strip().splitlines()[-1])
            flag = "" if r["added_mb"] <= TARGET_MB or what in ("download", "train") else f"  (target {TARGET_MB} MB)"
            print(f"{what:<10} {r['added_mb']:>12.0f} MB {r['seconds']:>8.1f}  {r['note']}{flag}")


if __name__ == "__main__":
    main()
