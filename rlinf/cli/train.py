"""``rlinf train``: one algorithm over K seeds, written as the episodes (and Q-table) CSV."""

from __future__ import annotations

import argparse

from rlinf.cli.common import (
    FLAG_NOTES,
    TRAIN_FLAGS,
    progress_bar,
    seed_blocks,
    seeds_per_table,
    warn_capped,
    write_table,
    write_table_stream,
)
from rlinf.cli.flags import add_config_flags, config_from_args
from rlinf.core.config import ConfigError, TrainConfig
from rlinf.core.history import TAIL_EPISODES
from rlinf.core.ids import RUN_ID_RULE, check_run_id
from rlinf.store.export import (
    EPISODE_COLUMNS,
    Q_COLUMNS,
    writable_target,
)


def add_train(sub) -> None:
    TrainConfig()
    p = sub.add_parser(
        "train",
        help="train an agent over seeds and write the episodes CSV",
        description="Train one algorithm over K seeds; seeds are S, S+1, ..., S+K-1.",
    )
    add_config_flags(p, TRAIN_FLAGS, notes=FLAG_NOTES)
    p.add_argument("--out", help="episodes CSV to write, Parquet if it ends in .parquet (needed unless --save)")
    p.add_argument("--q-out", help="also write the final Q-table CSV (or .parquet) here")
    p.add_argument("--run-id", help=f"run id in the CSV (default: derived from the config); {RUN_ID_RULE}")
    p.add_argument("--save", action="store_true", help="also keep the run in the run store ($RLINF_DB), chunk by chunk")
    p.set_defaults(handler=_train)


def _train(args: argparse.Namespace) -> int:

    config = config_from_args(args, TRAIN_FLAGS).validate()
    if args.run_id is not None:
        check_run_id(args.run_id)
    if args.out:
        writable_target(args.out)
    elif not args.save:
        raise ConfigError("give --out FILE, --save, or both")
    if args.q_out:
        writable_target(args.q_out)
    if args.save:
        from rlinf.core.training import TrainingRun
        from rlinf.store import catalog, saving

        start = TrainingRun.start(config, args.run_id)  # a bad env stops here, before the store is touched
        store = catalog.open_store()
        run = saving.train_and_save(config, store, start.run_id, on_progress=progress_bar("ep"), start=start)
        if args.out:
            write_table_stream(args.out, EPISODE_COLUMNS, seed_blocks(run))
    else:  # the file is written block by block while the next blocks train
        from rlinf.core.seed_blocks import BlockTraining

        training = BlockTraining(config, args.run_id)
        per_table = seeds_per_table(config.episodes) if args.out.lower().endswith(".parquet") else None
        write_table_stream(args.out, EPISODE_COLUMNS, training.episode_tables(per_table, progress_bar("seed")))
        run = training.run
    if args.q_out:
        write_table(args.q_out, Q_COLUMNS, run.q_table())
    last = min(TAIL_EPISODES, run.history.n)
    tail = run.history.tail_mean().mean()
    done = ([f"wrote {args.out}"] if args.out else []) + (["saved to the run store"] if args.save else [])
    print(
        f"{run.run_id}: {config.seeds} seed(s) x {run.episodes_done} episodes; "
        f"mean return of the last {last} episodes {tail:.2f}; {'; '.join(done)}"
    )
    if config.as_printed:
        warn_capped(args.command, int(run.history.truncated[:, : run.history.n].sum()), run.hyper.max_steps)
    return 0
