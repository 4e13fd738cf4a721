"""``python -m bench``: agent-steps per second of each kernel beside the study's own loop,
on one core and on every core, and how fast a run's table is written (CSV, Parquet, end to end).

The study's appendix code, as printed, steps gymnasium's env from Python once per step; its port
(rlinf.study.appendix, uncapped like the study) is timed in the same process.
"""

from __future__ import annotations

import contextlib
import functools
import io
import os
import tempfile
import time
from collections.abc import Callable, Sequence

import gymnasium as gym

from rlinf.core.algorithms import AgentState, train_chunk
from rlinf.core.blocks import CORES, train_blocks
from rlinf.core.config import ALGOS, TrainConfig
from rlinf.core.training import build_mdp, hyper_of, train
from rlinf.store.csvtext import csv_rows
from rlinf.store.export import EPISODE_COLUMNS, csv_chunks, write_csv
from rlinf.study.appendix import q_learning, soft_q_learning

ENV = "CliffWalking-v1"

Command = Callable[[Sequence[str]], int]
"""``rlinf.cli.main``: the bench is one of its commands, so the CLI hands itself in (no cycle)."""


def kernel_rates(
    algo: str, n_seeds: int, episodes: int, *, repeats: int = 10, budget_s: float = 20.0
) -> tuple[float, float]:
    """Best agent-steps/s on one core and on every core, over up to ``repeats`` trainings of
    ``n_seeds`` seeds each (fewer once ``budget_s`` is spent; at least one), alternating the two
    so that a burst of load elsewhere on the machine hits both columns alike."""
    config = TrainConfig(env=ENV, algo=algo, episodes=episodes)
    mdp = build_mdp(config)
    hyper = hyper_of(config, mdp)
    train_chunk(mdp, AgentState.fresh(mdp, [0]), hyper, 2)  # compile / load the cache
    best = {1: 0.0, CORES: 0.0}
    t_start = time.perf_counter()
    for r in range(repeats):
        seeds = [1000 * r + s for s in range(n_seeds)]
        for workers in sorted(best):
            t0 = time.perf_counter()
            steps = train_blocks(mdp, AgentState.fresh(mdp, seeds), hyper, episodes, workers=workers).steps
            best[workers] = max(best[workers], steps / (time.perf_counter() - t0))
        if time.perf_counter() - t_start > budget_s:
            break
    return best[1], best[CORES]


class _Budget(gym.Wrapper):
    """Counts the env's steps and ends the appendix loop (which has no budget of its own) once
    ``seconds`` have passed."""

    class Spent(Exception):
        pass

    def __init__(self, env: gym.Env, seconds: float) -> None:
        super().__init__(env)
        self.steps, self.deadline = 0, time.perf_counter() + seconds

    def step(self, action):
        if time.perf_counter() > self.deadline:
            raise self.Spent
        self.steps += 1
        return self.env.step(action)


def study_rate(soft: bool, budget_s: float = 3.0, beta: float = 1.0) -> float:
    """Steps/s of the study's q_learning / soft_q_learning as printed (rlinf.study.appendix:
    per-step env.step, uncapped), with the study's settings, for ``budget_s`` seconds."""
    env = _Budget(gym.make(ENV), budget_s)
    settings = dict(alpha=0.8, gamma=0.95, episodes=10**9, max_epsilon=0.9, min_epsilon=0.1, descent_ratio=0.001)
    learn = functools.partial(soft_q_learning, beta=beta) if soft else q_learning
    t0 = time.perf_counter()
    with contextlib.suppress(_Budget.Spent):
        learn(env, **settings)
    return env.steps / (time.perf_counter() - t0)


def export_rates(cli_main: Command, n_seeds: int, episodes: int, workdir: str) -> dict[str, float]:
    """Q-learning on ``n_seeds`` x ``episodes``: the kernel alone (every core, one call) in
    steps/s and episodes/s, the episodes table written as CSV and as Parquet in rows/s, and
    ``train --out`` end to end (training in chunks, the table, the file; ``cli_main``) in steps/s."""
    from rlinf.store.parquet import write_parquet

    config = TrainConfig(env=ENV, algo="q", episodes=episodes, seeds=n_seeds)
    mdp = build_mdp(config)
    hyper = hyper_of(config, mdp)
    t0 = time.perf_counter()
    kernel_steps = train_blocks(mdp, AgentState.fresh(mdp, config.seed_list), hyper, episodes).steps
    kernel_s = time.perf_counter() - t0
    table = train(config).episode_table()
    rows = len(table["seed"])
    t0 = time.perf_counter()
    write_csv(os.path.join(workdir, "bench.csv"), csv_chunks(EPISODE_COLUMNS, [table]))
    csv_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    write_parquet(os.path.join(workdir, "bench.parquet"), EPISODE_COLUMNS, [table])
    parquet_s = time.perf_counter() - t0
    argv = [
        "train",
        "--algo",
        "q",
        "--seeds",
        str(n_seeds),
        "--episodes",
        str(episodes),
        "--out",
        os.path.join(workdir, "train.csv"),
    ]
    t0 = time.perf_counter()
    with contextlib.redirect_stdout(io.StringIO()):
        cli_main(argv)
    end_to_end_s = time.perf_counter() - t0
    return {
        "kernel_steps": kernel_steps / kernel_s,
        "kernel_episodes": rows / kernel_s,
        "csv_rows": rows / csv_s,
        "parquet_rows": rows / parquet_s,
        "end_to_end_steps": kernel_steps / end_to_end_s,
    }


def sweep_rates(ray_address: str, seeds: int = 16, episodes: int = 1000) -> dict[str, float]:
    """The default β sweep (7 βs and the q row) over ``seeds`` seeds, locally and as Ray cells:
    wall time of each (Ray's start-up included when it is started for the call), cells/s, and
    whether the two tables are identical."""
    from rlinf.study.distributed import seed_blocks
    from rlinf.study.sweep import DEFAULT_BETAS, beta_sweep

    cells = (len(DEFAULT_BETAS) + 1) * len(seed_blocks(TrainConfig(seeds=seeds)))
    walls, tables = {}, {}
    for where, address in (("local", None), ("ray", ray_address)):
        t0 = time.perf_counter()
        result = beta_sweep(ENV, DEFAULT_BETAS, seeds=seeds, episodes=episodes, ray_address=address)
        walls[where] = time.perf_counter() - t0
        tables[where] = csv_rows(list(result.to_table()), result.to_table())
    return {"cells": cells, "local_s": walls["local"], "ray_s": walls["ray"], "same": tables["local"] == tables["ray"]}


def main(
    cli_main: Command, episodes: int = 1000, seeds: int = 128, budget_s: float = 3.0, ray_address: str | None = None
) -> None:
    """Print the tables: per algorithm, the 1-core and all-core rates over ``seeds`` seeds, their
    ratio, and the 1-core rate's ratio to the study's loop (q and the hard baselines against the
    study's q_learning, soft against its soft_q_learning); then the export rates; with
    ``ray_address``, the default sweep locally and on Ray. ``cli_main`` runs ``train --out``."""
    print(
        f"rlinf bench on {ENV}: {seeds} seeds x {episodes} episodes, study defaults "
        f"(alpha 0.8, gamma 0.95, eps 0.9->0.1 by 0.001, beta 1), {CORES} cores; {_load()}"
    )
    study = {"q": study_rate(False, budget_s), "soft": study_rate(True, budget_s)}
    print(
        f"study as printed (python loop over env.step): q {study['q']:,.0f} steps/s, soft {study['soft']:,.0f} steps/s"
    )
    print(f"{'algo':<16}{'1 core steps/s':>16}{f'{CORES} cores steps/s':>18}{f'{CORES}/1':>9}{'vs study':>10}")
    for algo in ALGOS:
        one, many = kernel_rates(algo, seeds, episodes)
        ref = study["soft" if algo == "soft" else "q"]
        print(f"{algo:<16}{one:>16,.0f}{many:>18,.0f}{many / one:>8.2f}x{one / ref:>9.0f}x")
    print(
        f"targets: q >= 10,000,000 and soft >= 5,000,000 steps/s on one core; >= 100x the study; "
        f"{CORES} cores >= 1.7x one core"
    )
    with tempfile.TemporaryDirectory(prefix="rlinf-bench-") as workdir:
        r = export_rates(cli_main, seeds, episodes, workdir)
    print(
        f"export, q {seeds} seeds x {episodes} episodes: kernel alone {r['kernel_steps']:,.0f} steps/s "
        f"= {r['kernel_episodes']:,.0f} episodes/s; episodes CSV {r['csv_rows']:,.0f} rows/s, "
        f"Parquet {r['parquet_rows']:,.0f} rows/s"
    )
    print(
        f"train --out end to end: {r['end_to_end_steps']:,.0f} steps/s = "
        f"{r['end_to_end_steps'] / r['kernel_steps']:.2f}x the kernel alone (target >= 0.5x); {_load()}"
    )
    from bench.targets import main as targets_main

    targets_main(cli_main, episodes=episodes, seeds=seeds)
    if ray_address is not None:
        w = sweep_rates(ray_address, episodes=episodes)
        print(
            f"sweep of the default betas, 16 seeds x {episodes} episodes = {w['cells']:.0f} cells: "
            f"locally {w['local_s']:.1f} s ({w['cells'] / w['local_s']:.2f} cells/s), on Ray ({ray_address}) "
            f"{w['ray_s']:.1f} s ({w['cells'] / w['ray_s']:.2f} cells/s); same table: "
            f"{'yes' if w['same'] else 'NO'}; {_load()}"
        )


def _load() -> str:
    """The machine's load, printed beside the figures: other work skews them."""
    one, five, _ = os.getloadavg()
    return f"load average {one:.2f} (1 min), {five:.2f} (5 min)"
