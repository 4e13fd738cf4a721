"""``rlinf sweep``: soft Q over a list of β, beside the exact soft-optimal values."""

from __future__ import annotations

import argparse

from rlinf.cli.common import FLAG_NOTES, SWEEP_FLAGS, add_ray_flag, progress_bar, warn_capped, write_table
from rlinf.cli.flags import add_config_flags
from rlinf.core.config import RANGES, TrainConfig
from rlinf.store.export import (
    writable_target,
)


def add_sweep(sub) -> None:
    TrainConfig()
    p = sub.add_parser(
        "sweep",
        help="soft Q over a beta grid beside hard Q and the exact policies; writes the sweep CSV",
        description="Train soft Q at every beta and hard Q-learning on the same seeds, solve each "
        "exactly, and write one CSV row per beta plus one for the hard reference.",
    )
    p.add_argument(
        "--betas",
        default="0.1,0.3,1,3,10,30,100",
        help=f"comma-separated betas, each in {RANGES['beta']} (default 0.1,0.3,1,3,10,30,100)",
    )
    add_config_flags(
        p,
        SWEEP_FLAGS,
        defaults={"seeds": 5},
        notes={**FLAG_NOTES, "as_printed": FLAG_NOTES["as_printed"] + "; exact columns solve the same updates"},
    )
    p.add_argument("--tail", type=int, default=100, help="final value = mean of the last N episodes (default 100)")
    p.add_argument("--band", choices=("ci95", "sem", "std"), default="ci95", help="band over seeds (default ci95)")
    p.add_argument("--out", required=True, help="sweep CSV to write (Parquet if it ends in .parquet)")
    add_ray_flag(
        p,
        "train seed blocks as Ray tasks: on the cluster at ADDRESS (auto: the running one), "
        "or on a Ray started for the call when no ADDRESS is given; same CSV. Needs rlinf[ray]",
    )
    p.add_argument(
        "--save",
        action="store_true",
        help="also keep each (algo, beta) training in the run store ($RLINF_DB) as one run, "
        "saved once as soon as it is whole (on Ray: when its last seed block arrives)",
    )
    p.set_defaults(handler=_sweep)


def _sweep(args: argparse.Namespace) -> int:
    from rlinf.core.config import parse_betas
    from rlinf.study.sweep import SWEEP_COLUMNS, beta_sweep

    betas = parse_betas(args.betas)
    writable_target(args.out)
    bar = progress_bar("cell" if args.ray else "training")
    settings = {name: getattr(args, name) for name in SWEEP_FLAGS if name != "env"}
    saved = []
    if args.save:
        from rlinf.core.config import TrainConfig
        from rlinf.store import catalog, saving

        base = TrainConfig(env=args.env, algo="q", **settings).validate()
        configs = [base, *(base.with_(algo="soft", beta=b).validate() for b in betas)]  # as beta_sweep trains
        saving.distinct_run_ids(configs)  # before the store is opened (or created)
        store = catalog.open_store()
        saving.check_new_runs(store, configs)  # all or nothing: refuse before the first training

        def keep(run) -> None:
            saving.save_trained(store, run)
            saved.append(run.run_id)

    result = beta_sweep(
        args.env,
        betas,
        **settings,
        tail=args.tail,
        band=args.band,
        ray_address=args.ray,
        on_progress=bar,
        on_trained=keep if args.save else None,
    )
    write_table(args.out, SWEEP_COLUMNS, result.to_table())
    reach = result.first_beta_reaching_hard()
    where = f"from beta {reach:g} on" if reach is not None else "at no beta of the grid"
    print(
        f"{args.env}: soft Q at {len(betas)} betas x {args.seeds} seed(s) x {args.episodes} episodes; "
        f"its final return reaches Q-learning's {result.hard_summary('return')[0]:.2f} (within 10%) {where}; "
        f"wrote {args.out}" + (f"; saved {len(saved)} run(s) to the run store" if args.save else "")
    )
    if args.as_printed:
        warn_capped(args.command, result.capped, result.max_steps)
    return 0
