"""``python -m rlinf ...``: train, solve and benchmark without the dashboard.

Bad input exits 2 with one line on stderr naming what was wrong; nothing half-written is left.
"""

from __future__ import annotations

import argparse
import functools
import json
import math
import os
import sys
from collections.abc import Iterable, Iterator, Sequence

from rlinf import cli_demos
from rlinf.cli_flags import add_config_flags, add_field_flags, config_from_args
from rlinf.cli_robust import add_robust
from rlinf.core.config import AS_PRINTED_MAX_STEPS, RANGES, ConfigError, TrainConfig, check_beta
from rlinf.core.exact import METHODS, SolverError, evaluate, soft_policy_value, solve
from rlinf.core.history import TAIL_EPISODES
from rlinf.core.ids import RUN_ID_RULE, check_run_id
from rlinf.core.mdp import EnvError, TabularMDP, compile_env
from rlinf.core.numbers import fmt as format_number
from rlinf.store.export import (
    EPISODE_COLUMNS,
    Q_COLUMNS,
    TableFileError,
    writable_target,
    write_tables,
)
from rlinf.store.runstore import RunStore, StoreError

USAGE_ERRORS = (ConfigError, EnvError, TableFileError, SolverError, StoreError, ValueError)
"""Errors a user's input can cause: reported in one line, exit status 2."""
TRAIN_FLAGS = (
    "env",
    "algo",
    "episodes",
    "seeds",
    "seed",
    "alpha",
    "gamma",
    "eps_start",
    "eps_end",
    "eps_decay",
    "beta",
    "max_steps",
    "as_printed",
)
"""TrainConfig fields that ``train`` takes as flags (``sweep`` takes all but algo and beta)."""
SWEEP_FLAGS = tuple(f for f in TRAIN_FLAGS if f not in ("algo", "beta"))
AS_PRINTED_HELP = (
    f"q and soft only; the 'no step cap' is a safety cap of {AS_PRINTED_MAX_STEPS:,} steps, warned about if hit"
)
FLAG_NOTES = {
    "max_steps": f"as printed the cap is {AS_PRINTED_MAX_STEPS:,}, warned about if hit",
    "as_printed": AS_PRINTED_HELP,
}
"""What a flag's help adds to its config field's docstring, command-line specifics only."""


def main(argv: Sequence[str] | None = None) -> int:
    parser = _parser()
    args = parser.parse_args(argv)
    try:
        return args.handler(args)
    except USAGE_ERRORS as exc:
        print(f"rlinf {args.command}: error: {exc}", file=sys.stderr)
        return 2


class _Parser(argparse.ArgumentParser):
    """argparse with the house rule for errors: one line on stderr, exit status 2."""

    def error(self, message: str) -> None:
        self.exit(2, f"{self.prog}: error: {message} (see --help)\n")


def _parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="rlinf" if os.path.basename(sys.argv[0]) == "rlinf" else "python -m rlinf",
        description="Tabular RL as inference: train Q / SARSA / Expected SARSA / soft Q, solve exactly, benchmark.",
    )
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    _add_train(sub)
    _add_solve(sub)
    _add_sweep(sub)
    _add_runs(sub)
    _add_multigoal(sub)
    _add_presets(sub)
    add_robust(sub)
    cli_demos.add_commands(sub)
    bench = sub.add_parser("bench", help="agent-steps/s of every kernel beside the study's own loop")
    bench.add_argument("--episodes", type=int, default=1000, help="episodes per seed (default 1000)")
    bench.add_argument("--seeds", type=int, default=128, help="seeds trained per measurement (default 128)")
    bench.add_argument("--budget", type=float, default=3.0, help="seconds for each study loop (default 3)")
    bench.add_argument(
        "--ray",
        nargs="?",
        const="local",
        default=None,
        metavar="ADDRESS",
        help="also time the default sweep locally and on Ray (a local Ray without ADDRESS)",
    )
    bench.add_argument(
        "--targets",
        action="store_true",
        help="only issue 26's figures (kernels vs a plain C loop, train --out on 1 and every core, "
        "the study pages' defaults, a cold start), each beside the figure before",
    )
    bench.add_argument("--finetune", action="store_true", help="with --targets: only the fine-tuning page's row")
    bench.set_defaults(handler=_bench)
    return parser


def _add_train(sub) -> None:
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


def _add_solve(sub) -> None:
    p = sub.add_parser("solve", help="exact solution: value iteration, soft VI or the exact posterior")
    p.add_argument("--env", default="CliffWalking-v1", help="gymnasium id with a P table")
    p.add_argument(
        "--method",
        choices=METHODS,
        default="hard",
        help="hard: value iteration; soft: soft VI (variational); posterior: exact posterior",
    )
    p.add_argument(
        "--beta",
        type=float,
        default=1.0,
        help=f"reward scale for soft/posterior (default 1; allowed: {RANGES['beta']})",
    )
    p.add_argument("--gamma", type=float, default=0.95, help="discount (default 0.95)")
    p.add_argument(
        "--as-printed",
        action="store_true",
        help="the fixed point of the study's appendix updates: the terminal row of Q stays 0, so "
        "V(terminal) = log|A| (soft, posterior) or 0 (hard); hard policy = first-index argmax",
    )
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument(
        "--trace", metavar="FILE", help="also write every sweep to this CSV: method,sweep,state,row,col,v,delta"
    )
    p.set_defaults(handler=_solve)


def _train(args: argparse.Namespace) -> int:

    config = config_from_args(args, TRAIN_FLAGS).validate()
    if args.run_id is not None:
        check_run_id(args.run_id)
    if args.out:
        writable_target(args.out)
    elif not args.save:
        raise ValueError("give --out FILE, --save, or both")
    if args.q_out:
        writable_target(args.q_out)
    if args.save:
        from rlinf.core.training import TrainingRun
        from rlinf.store import catalog, saving

        start = TrainingRun.start(config, args.run_id)  # a bad env stops here, before the store is touched
        store = catalog.open_store()
        run = saving.train_and_save(config, store, start.run_id, on_progress=_bar("ep"), start=start)
        if args.out:
            _write_tables(args.out, EPISODE_COLUMNS, _seed_blocks(run))
    else:  # the file is written block by block while the next blocks train
        from rlinf.core.seed_blocks import BlockTraining

        training = BlockTraining(config, args.run_id)
        per_table = _seeds_per_table(config.episodes) if args.out.lower().endswith(".parquet") else None
        _write_tables(args.out, EPISODE_COLUMNS, training.episode_tables(per_table, _bar("seed")))
        run = training.run
    if args.q_out:
        _write_table(args.q_out, Q_COLUMNS, run.q_table())
    last = min(TAIL_EPISODES, run.history.n)
    tail = run.history.tail_mean().mean()
    done = ([f"wrote {args.out}"] if args.out else []) + (["saved to the run store"] if args.save else [])
    print(
        f"{run.run_id}: {config.seeds} seed(s) x {run.episodes_done} episodes; "
        f"mean return of the last {last} episodes {tail:.2f}; {'; '.join(done)}"
    )
    if config.as_printed:
        _warn_capped(args.command, int(run.history.truncated[:, : run.history.n].sum()), run.hyper.max_steps)
    return 0


def _warn_capped(command: str, capped: int, cap: int) -> None:
    """As printed there is no step cap: say so on stderr if the safety cap ever cut an episode."""
    if capped:
        print(
            f"rlinf {command}: warning: {capped} episode(s) hit the step cap of {cap:,} steps and were "
            "cut (truncated = 1); the study's code has no cap",
            file=sys.stderr,
        )


def _bar(unit: str):
    """A progress bar on stderr (shown on a terminal only) as an ``on_progress(done, total)``
    (rlinf.core.progress); it closes when done reaches total."""
    from tqdm import tqdm

    bar = tqdm(unit=unit, file=sys.stderr, disable=not sys.stderr.isatty())

    def update(done: int, total: int) -> None:
        bar.total = total
        bar.update(done - bar.n)
        if done == total:
            bar.close()

    return update


def _write_table(path: str, columns: Sequence[str], table: dict) -> None:
    """The table as Parquet when ``path`` ends in .parquet (pyarrow loads only then), else CSV."""
    _write_tables(path, columns, [table])


def _write_tables(path: str, columns: Sequence[str], tables: Iterable[dict]) -> None:
    """The tables, stacked, written as they come (one in memory at a time)."""
    write_tables(path, columns, tables)


def _seed_blocks(run, rows: int = 50_000) -> Iterator[dict]:
    """The run's episodes-CSV rows a block of seeds at a time (about ``rows`` rows each), in the
    usual seed-major order, so writing 10 M rows never builds them all as text or lists at once."""
    from rlinf.core.training import episode_table

    history, config = run.history, run.config
    step = _seeds_per_table(history.n, rows)
    for first in range(0, history.n_seeds, step):
        part = history.view(slice(first, first + step))  # some seeds' rows, no copy
        seeds = config.with_(seed=config.seed + first, seeds=part.returns.shape[0])
        yield episode_table(run.run_id, seeds, run.hyper.gamma, part)


def _seeds_per_table(episodes: int, rows: int = 50_000) -> int:
    """Seeds per written table (Parquet: per row group), about ``rows`` rows each."""
    return max(1, rows // max(1, episodes))


def _solve(args: argparse.Namespace) -> int:
    check_beta(args.beta)  # the range every other command and page holds (and tests)
    mdp = compile_env(args.env)
    if args.trace:
        writable_target(args.trace)
    sol = solve(mdp, args.method, beta=args.beta, gamma=args.gamma, as_printed=args.as_printed)
    if args.trace:
        _write_trace(args, mdp)
    ev = evaluate(mdp, sol.pi)
    scale = 1.0 if args.method == "hard" else args.beta
    v_end = float(sol.v[mdp.terminal][0]) if mdp.terminal.any() else 0.0  # log|A| for soft as printed, else 0
    achieved = (
        mdp.start
        @ soft_policy_value(mdp, sol.pi, beta=args.beta, gamma=args.gamma, terminal_value=v_end)
        / args.beta
        * scale
    )
    result = {
        "env": args.env,
        "method": args.method,
        "beta": args.beta,
        "gamma": args.gamma,
        "as_printed": args.as_printed,
        "units": "reward" if args.method == "hard" else "beta*reward",
        "v_start": sol.v_start(mdp),
        "policy_soft_value": float(achieved),
        "v_start_reward": sol.v_start(mdp) / scale,
        "policy_soft_value_reward": float(achieved) / scale,
        "expected_return": ev.expected_return,
        "expected_length": ev.expected_length,
        "mean_entropy": ev.mean_entropy,
        "iterations": sol.iterations,
    }
    if args.json:
        print(json.dumps(result))
        return 0
    units = "" if args.method == "hard" else " (beta-scaled units)"
    fmt = functools.partial(format_number, digits=".4f", never="never ends (null)")
    print(f"{args.env} {args.method} beta={args.beta:g} gamma={args.gamma:g}{' as printed' if args.as_printed else ''}")
    print(f"V(start)         {result['v_start']:.4f}{units}")
    print(f"policy achieves  {result['policy_soft_value']:.4f}{units} (its soft value at beta under the true dynamics)")
    print(f"expected return  {fmt(ev.expected_return)}")
    print(f"expected length  {fmt(ev.expected_length)}")
    return 0


def _write_trace(args: argparse.Namespace, mdp: TabularMDP) -> None:
    """The sweeps ``solve`` just made, one CSV row per (sweep, state)."""
    from rlinf.core.dp_steps import TRACE_COLUMNS, start, sweeps, trace_table

    first = start(mdp, args.method, beta=args.beta, as_printed=args.as_printed)  # sweep 0, the same convention
    items = [first, *sweeps(mdp, args.method, beta=args.beta, gamma=args.gamma, as_printed=args.as_printed)]
    _write_table(args.trace, TRACE_COLUMNS, trace_table(mdp, items))  # Parquet for a .parquet name


def _bench(args: argparse.Namespace) -> int:
    from rlinf.bench import main as bench_main

    TrainConfig(episodes=args.episodes, seeds=args.seeds).validate()  # the ranges training has, before any timing
    if not (math.isfinite(args.budget) and args.budget > 0):
        raise ConfigError(f"budget must be a number of seconds > 0, got {args.budget:g}")
    if args.ray:  # before the local part's minutes, not after them
        from rlinf.study.distributed import require_ray

        require_ray()
    if args.targets:
        from rlinf.bench_targets import finetune_row
        from rlinf.bench_targets import main as targets_main

        if args.finetune:
            finetune_row(main)
        else:
            targets_main(main, episodes=args.episodes, seeds=args.seeds)
        return 0
    bench_main(main, episodes=args.episodes, seeds=args.seeds, budget_s=args.budget, ray_address=args.ray)
    return 0


def _add_presets(sub) -> None:
    p = sub.add_parser(
        "presets",
        help="the study's Fig. 3.4 / 3.5 presets: last-100 returns, corrected and as printed",
        description="Train each preset's agents (the study's settings, 1000 episodes) in both modes "
        "and print, per agent, the mean +- std over seeds of each seed's mean return over "
        "its last 100 episodes.",
    )
    p.add_argument(
        "--figure", choices=("3.4", "3.5"), action="append", help="a preset to measure (repeatable; default both)"
    )
    p.add_argument("--seeds", type=int, default=30, help="number of seeds K (default 30)")
    p.add_argument("--seed", type=int, default=0, help="first seed S (default 0)")
    p.add_argument(
        "--uncapped",
        action="store_true",
        help="measure the corrected mode without its 10,000-step cap (the as-printed safety cap instead)",
    )
    p.add_argument(
        "--json",
        action="store_true",
        help="print only JSON: per figure, mode and algorithm last100_mean, last100_std, capped_in_window",
    )
    p.set_defaults(handler=_presets)


def _presets(args: argparse.Namespace) -> int:
    from rlinf.study.presets import cap_note, preset_tail_stats

    TrainConfig(seeds=args.seeds, seed=args.seed).validate()
    out: dict = {"uncapped": args.uncapped, "figures": {}}
    for figure in args.figure or ("3.4", "3.5"):
        stats = preset_tail_stats(f"Fig. {figure}", seeds=args.seeds, seed=args.seed, uncapped=args.uncapped)
        modes = out["figures"].setdefault(figure, {"corrected": {}, "as_printed": {}})
        for s in stats:
            modes["as_printed" if s.as_printed else "corrected"][s.algo] = s.as_dict()
        if args.json:
            continue
        print(f"Fig. {figure}: mean return of the last 100 episodes, mean +- std over {args.seeds} seeds")
        for s in stats:
            capped = f" ({s.capped} episode(s) cut at the step cap)" if s.capped and not cap_note(s, None) else ""
            print(f"  {s.label:<32}{s.mean:>10.2f} +- {s.std:.2f}{capped}{cap_note(s, None)}")
            if s.as_printed or s.uncapped:
                _warn_capped(args.command, s.capped, AS_PRINTED_MAX_STEPS)
        if any(cap_note(s, None) for s in stats):
            print("  (presets --uncapped measures the corrected mode without the cap)")
    if args.json:
        print(json.dumps(out))
    return 0


def _add_sweep(sub) -> None:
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
    p.add_argument(
        "--ray",
        nargs="?",
        const="local",
        default=None,
        metavar="ADDRESS",
        help="train seed blocks as Ray tasks: on the cluster at ADDRESS (auto: the running one), "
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
    bar = _bar("cell" if args.ray else "training")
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
    _write_table(args.out, SWEEP_COLUMNS, result.to_table())
    reach = result.first_beta_reaching_hard()
    where = f"from beta {reach:g} on" if reach is not None else "at no beta of the grid"
    print(
        f"{args.env}: soft Q at {len(betas)} betas x {args.seeds} seed(s) x {args.episodes} episodes; "
        f"its final return reaches Q-learning's {result.hard_summary('return')[0]:.2f} (within 10%) {where}; "
        f"wrote {args.out}" + (f"; saved {len(saved)} run(s) to the run store" if args.save else "")
    )
    if args.as_printed:
        _warn_capped(args.command, result.capped, result.max_steps)
    return 0


def _add_runs(sub) -> None:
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
        raise ValueError(f"{exc}; continue it from that browser's Train page or Run library") from None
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


def _add_multigoal(sub) -> None:
    from rlinf.core.envs import GOAL_NAMES
    from rlinf.study.finetune import FINETUNE_COLUMNS
    from rlinf.study.goals import GOALS_COLUMNS, SEED_COLUMNS
    from rlinf.study.multigoal import HARD_POLICIES, SIZE_RANGE, MultiGoalConfig

    common = argparse.ArgumentParser(add_help=False)
    add_field_flags(
        common,
        MultiGoalConfig,
        {
            "seeds": "seeds",
            "seed": "seed",
            "beta": "beta",
            "size": "size",
            "hard-policy": "hard_policy",
            "perturb": "perturb",
        },
        ranges={"seed": f"in {RANGES['seed']}", "size": SIZE_RANGE},
        choices={"hard_policy": HARD_POLICIES},
        metavars={"perturb": "EPS"},
    )
    common.add_argument("--out", required=True, help="CSV to write (Parquet if it ends in .parquet)")
    common.add_argument(
        "--ray",
        nargs="?",
        const="local",
        default=None,
        metavar="ADDRESS",
        help="train (agent or condition, seed block) cells as Ray tasks: on the cluster at ADDRESS "
        "(auto: the running one), or on a Ray started for the call when no ADDRESS is "
        "given; same CSV. Needs rlinf[ray]",
    )
    p = sub.add_parser(
        "goals",
        parents=[common],
        help="which MultiGoal goal each rollout of hard and soft agents reaches",
        description="Train Q-learning and soft Q on rlinf/MultiGoal-v0 (all four goals pay), then roll "
        "out each seed's policy without exploration. CSV columns: " + ",".join(GOALS_COLUMNS) + ". "
        "--seeds-out: one row per (agent, seed), exact: " + ",".join(SEED_COLUMNS) + ".",
    )
    add_field_flags(p, MultiGoalConfig, {"episodes": "pretrain_episodes", "rollouts": "n_rollouts"})
    p.add_argument(
        "--seeds-out", help="also write each seed's exact goal distribution, goal entropy and largest share here"
    )
    p.set_defaults(handler=_goals)
    p = sub.add_parser(
        "finetune",
        parents=[common],
        help="pretrain on MultiGoal, fine-tune where one goal pays, vs scratch",
        description="Pretrain hard and soft agents on rlinf/MultiGoal-v0, fine-tune each pretraining with both "
        "learners (conditions <start>/<learner>) on a variant where only --goal pays, beside both learners "
        "from scratch. CSV columns: "
        + ",".join(FINETUNE_COLUMNS)
        + " (return/length: the training episode; eval_return: exact expected return of the policy "
        "without exploration after it; p_goal: its probability of ending at the paying goal; with --goal all "
        "the condition reads <start>/<learner>@<goal>).",
    )
    add_field_flags(
        p,
        MultiGoalConfig,
        {
            "goal": "goal",
            "pretrain": "pretrain_episodes",
            "episodes": "finetune_episodes",
            "finetune-eps": "finetune_eps",
            "threshold": "threshold",
            "hold": "hold",
        },
        choices={"goal": (*GOAL_NAMES, "all")},
        notes={"goal": "or all: each of the four in turn"},
    )
    p.add_argument(
        "--replicates",
        type=int,
        default=2,
        metavar="R",
        help="disjoint seed blocks S..S+K-1, S+K..S+2K-1, ... the verdict is tested in; robust only if every "
        "block agrees (default 2)",
    )
    p.add_argument(
        "--json",
        action="store_true",
        help='print only the verdict as JSON: {"learners": {"q": ..., "soft": ...}} (see README)',
    )
    p.set_defaults(handler=_finetune)


def _multigoal_config(args: argparse.Namespace, **fixed):
    """The validated MultiGoalConfig of the flags (every field a flag sets), with ``fixed`` fields
    set; MultiGoalConfig.validate bounds seeds, rollouts and seeds x rollouts before anything is
    allocated."""
    from dataclasses import fields

    from rlinf.study.multigoal import MultiGoalConfig

    given = {f.name: getattr(args, f.name) for f in fields(MultiGoalConfig) if hasattr(args, f.name)}
    return MultiGoalConfig(**{**given, **fixed}).validate()


def _goals(args: argparse.Namespace) -> int:
    from rlinf.study.goals import GOALS_COLUMNS, SEED_COLUMNS, goals_experiment

    config = _multigoal_config(args)
    writable_target(args.out)
    if args.seeds_out:
        writable_target(args.seeds_out)
    result = goals_experiment(config, ray_address=args.ray, on_progress=_bar("cell"))
    _write_table(args.out, GOALS_COLUMNS, result.table())
    if args.seeds_out:
        _write_table(args.seeds_out, SEED_COLUMNS, result.seed_table())
    for agent, row in result.summary().items():
        print(
            f"{agent}: goal entropy {row['goal_entropy']:.3f} nats, largest goal share {row['largest_share']:.3f} "
            f"(means over seeds, exact); {row['seeds_committed']}/{config.seeds} seeds committed to one goal; "
            f"{row['seeds_tied_at_start']}/{config.seeds} tied at the start"
        )
    print(result.verdict())
    print(f"wrote {args.out}" + (f" and {args.seeds_out}" if args.seeds_out else ""))
    return 0


def _finetune(args: argparse.Namespace) -> int:
    from dataclasses import replace

    from rlinf.core.envs import GOAL_NAMES
    from rlinf.study.finetune import FINETUNE_COLUMNS, MAX_REPLICATES, pretrain_finetune

    goals = GOAL_NAMES if args.goal == "all" else (args.goal,)
    config = _multigoal_config(args, goal=goals[0])
    if not 1 <= args.replicates <= MAX_REPLICATES:
        raise ConfigError(f"replicates must be in 1..{MAX_REPLICATES}, got {args.replicates}")
    replace(config, seeds=config.seeds * args.replicates).validate()  # every block's seeds, bounded
    writable_target(args.out)
    result = pretrain_finetune(
        config,
        goals=goals,
        ray_address=args.ray,
        on_progress=_bar("episode"),
        replicates=args.replicates,
    )
    _write_table(args.out, FINETUNE_COLUMNS, result.table())
    if args.json:
        print(json.dumps(result.as_json()))
        return 0
    run = next(iter(result.runs.values()))
    print(
        f"paying goal(s): {', '.join(goals)}; reached = within {1 - config.threshold:g} x |optimum| of the own "
        f"learner's optimum (q {run.optimum['q']:.2f}, soft {run.optimum['soft']:.2f}) for {config.hold} "
        f"evaluations"
    )
    for cond, row in result.summary().items():
        median = "never (censored)" if row["median_episodes"] == float("inf") else f"{row['median_episodes']:.1f}"
        print(
            f"{cond}: reached and held by {row['held']}/{row['runs']} runs ({row['censored']} censored), median "
            f"{median} episodes; mean expected return over fine-tuning {row['mean_return']:.2f}, at the end "
            f"{row['final_return']:.2f}"
        )
    print(result.verdict())
    print(f"wrote {args.out}")
    return 0
