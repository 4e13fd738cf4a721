"""``python -m bench --targets``: the speed targets, each measured now and printed beside the figure
the issue reported before the speed work, with the machine's load average.

Kernel figures are read against the plain C loop of ``bench._c_reference`` (same rules, same
outcomes, checked), timed interleaved with the kernel, best of several short runs, so a burst
of load elsewhere hits both alike. ``train --out`` end to end runs in a child process pinned
to 1 core or to every core (start-up excluded: the child times the command after its imports
and a warm-up call). The study pages' defaults are timed through the CLI in this process. In a
checkout, the last lines are ``python -m bench.startup``'s: the first Start of fresh clones in
Debian's chromium.
"""

from __future__ import annotations

import contextlib
import io
import json
import os
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np

from bench._c_reference import compiler, train_c
from rlinf.core.algorithms import AgentState, train_chunk
from rlinf.core.blocks import CORES, train_blocks
from rlinf.core.config import TrainConfig
from rlinf.core.training import build_mdp, hyper_of

ENV = "CliffWalking-v1"
BEFORE = {
    "kernel_q": "42.6 M steps/s = 0.63x C (68 M)",
    "kernel_soft10": "0.47x C",
    "end_to_end_1": "25.7 M steps/s = 0.38x C",
    "end_to_end_ratio": "1.26x (the kernel alone: 1.76x)",
    "sweep_page": "~7 s under load (5 seeds: 5.1 s)",
    "goals": "0.8 s",
    "cold_start": "5.2 s (bench/startup.py, cold cache)",
    "finetune": "15.2 s (the page ~18 s); e708e66: 4.33-4.77 s (process start included)",
}
"""Issue 26's figures, measured on this machine before the speed work."""

Command = Callable[[Sequence[str]], int]
"""``rlinf.cli.main``, handed in by the CLI (which runs this bench): no import cycle."""

_CHILD = """
import contextlib, io, json, os, sys, time
cores, argv = int(sys.argv[1]), sys.argv[2:]
os.sched_setaffinity(0, sorted(os.sched_getaffinity(0))[:cores])
from rlinf.cli import main
from rlinf.core.warmup import warm_kernels
warm_kernels()
best = (float("inf"), 0.0)
for _ in range(3):
    t0, c0 = time.perf_counter(), time.process_time()
    with contextlib.redirect_stdout(io.StringIO()):
        main(argv)
    best = min(best, (time.perf_counter() - t0, time.process_time() - c0))
print(json.dumps(best))
"""


def kernel_vs_c(algo: str, beta: float, episodes: int, repeats: int = 8, n_seeds: int = 8) -> dict:
    """Best 1-core steps/s of the kernel and of the C loop on the same seeds, interleaved, and
    whether their episodes (returns, lengths, entropies) are identical."""
    config = TrainConfig(env=ENV, algo=algo, beta=beta, episodes=episodes)
    mdp = build_mdp(config)
    hyper = hyper_of(config, mdp)
    seeds = list(range(n_seeds))
    train_chunk(mdp, AgentState.fresh(mdp, [0]), hyper, 2)
    best = {"kernel": np.inf, "c": np.inf}
    same = True
    for _ in range(repeats):
        t0 = time.perf_counter()
        chunk = train_chunk(mdp, AgentState.fresh(mdp, seeds), hyper, episodes, threads=False)
        best["kernel"] = min(best["kernel"], time.perf_counter() - t0)
        t0 = time.perf_counter()
        out = train_c(mdp, AgentState.fresh(mdp, seeds), hyper, episodes)
        best["c"] = min(best["c"], time.perf_counter() - t0)
        same = same and all(
            np.array_equal(getattr(chunk, k), out[k].astype(getattr(chunk, k).dtype))
            for k in ("returns", "lengths", "truncated", "entropy")
        )
    steps = chunk.steps
    return {"kernel": steps / best["kernel"], "c": steps / best["c"], "same": same}


def end_to_end(n_seeds: int, episodes: int, cores: int, workdir: str) -> tuple[float, float]:
    """Steps/s of ``train --out`` (q, CSV) in a child pinned to ``cores`` cores, start-up
    excluded: per second of wall time, and per second of the CPU time it used."""
    config = TrainConfig(env=ENV, algo="q", episodes=episodes, seeds=n_seeds)
    mdp = build_mdp(config)
    steps = train_blocks(mdp, AgentState.fresh(mdp, config.seed_list), hyper_of(config, mdp), episodes).steps
    argv = ["train", "--seeds", str(n_seeds), "--episodes", str(episodes), "--out", os.path.join(workdir, "e.csv")]
    wall, cpu = json.loads(_child([str(cores), *argv]))
    return steps / wall, steps / cpu


def _child(args: list[str], env: dict | None = None, code: str = _CHILD) -> str:
    proc = subprocess.run(
        [sys.executable, "-c", code, *args],
        capture_output=True,
        text=True,
        timeout=600,
        env={**os.environ, **(env or {})},
        check=True,
    )
    return proc.stdout.strip().splitlines()[-1]


def cli_seconds(cli_main: Command, argv: list[str], repeats: int = 2) -> tuple[float, float]:
    """Best wall time of ``python -m rlinf ARGV`` run in this process (kernels already loaded),
    and the CPU time (every thread) that run used; ``cli_main`` is rlinf.cli.main, handed in."""
    best = (np.inf, 0.0)
    for _ in range(repeats):
        t0, c0 = time.perf_counter(), time.process_time()
        with contextlib.redirect_stdout(io.StringIO()):
            cli_main(argv)
        best = min(best, (time.perf_counter() - t0, time.process_time() - c0))
    return best


_COLD = """
import sys, time
t0 = time.perf_counter()
from rlinf.core.warmup import warm_kernels
imported = time.perf_counter()
warm_kernels()
print(f"{imported - t0} {time.perf_counter() - imported}")
"""


def first_chunk(cache_dir: str) -> tuple[float, float]:
    """Seconds a fresh process takes to import the library and to train its first chunk with
    numba's cache in ``cache_dir`` (empty: a fresh checkout; filled: every later start)."""
    imported, chunk = _child([], env={"NUMBA_CACHE_DIR": cache_dir}, code=_COLD).split()
    return float(imported), float(chunk)


STARTUP = Path(__file__).resolve().parents[1] / "bench" / "startup.py"
"""The browser bench of a fresh checkout's first Start: in a checkout only (not in the package)."""


def startup_lines(timeout: float = 900.0) -> list[str]:
    """What ``python -m bench.startup`` prints (fresh clones of HEAD started in Debian's chromium:
    installed, without the install step, restarted), or why it did not run."""
    if not STARTUP.exists():
        return [f"Start -> moving curve: skipped, {STARTUP} is in a checkout only"]
    proc = subprocess.run(
        [sys.executable, "-m", "bench.startup"], cwd=STARTUP.parents[1], capture_output=True, text=True, timeout=timeout
    )
    if proc.returncode != 0:
        why = (proc.stderr.strip().splitlines() or ["no output"])[-1]
        return [f"Start -> moving curve: bench/startup.py failed ({why})"]
    return proc.stdout.splitlines()


def main(cli_main: Command, episodes: int = 1000, seeds: int = 128) -> None:
    """Print each of issue 26's rows: now, before, target."""
    print(f"issue 26 targets on {ENV}, {CORES} cores; {_load()}")
    row = "{:<58}{:<44}{:<40}{}"
    print(row.format("what", "now", "before (issue 26)", "target"))
    c_q = None
    if compiler() is None:
        print("kernel vs C: skipped, no C compiler (set CC)")
    else:
        for key, algo, beta, target in (("kernel_q", "q", 1.0, 0.8), ("kernel_soft10", "soft", 10.0, 0.7)):
            r = kernel_vs_c(algo, beta, episodes)
            c_q = r["c"] if c_q is None else c_q
            print(
                row.format(
                    f"kernel {algo}{' beta 10' if beta != 1 else ''}, 1 core (8 seeds x {episodes}) vs C",
                    f"{r['kernel'] / 1e6:.1f} M vs C {r['c'] / 1e6:.1f} M = {r['kernel'] / r['c']:.2f}x"
                    f"{'' if r['same'] else ' (NOT the same episodes)'}",
                    BEFORE[key],
                    f">= {target}x C; {_load()}",
                )
            )
    with tempfile.TemporaryDirectory(prefix="rlinf-bench-") as workdir:
        one, one_cpu = end_to_end(seeds, episodes, 1, workdir)
        many, _ = end_to_end(seeds, episodes, CORES, workdir)
        versus = "" if c_q is None else f" = {one / c_q:.2f}x C"
        print(
            row.format(
                f"train --out, q {seeds} seeds x {episodes}, 1 core",
                f"{one / 1e6:.1f} M steps/s{versus} ({one_cpu / 1e6:.1f} M per CPU s)",
                BEFORE["end_to_end_1"], f">= 0.6x C; {_load()}",
            )
        )  # fmt: skip
        print(
            row.format(
                f"train --out, {CORES} cores / 1 core", f"{many / one:.2f}x ({many / 1e6:.1f} M steps/s)",
                BEFORE["end_to_end_ratio"], f">= 1.7x; {_load()}",
            )
        )  # fmt: skip
        out = os.path.join(workdir, "out.csv")
        page, page_cpu = cli_seconds(cli_main, ["sweep", "--env", ENV, "--seeds", "3", "--out", out])
        five, _ = cli_seconds(cli_main, ["sweep", "--env", ENV, "--seeds", "5", "--out", out])
        print(
            row.format(
                "sweep --env CliffWalking-v1, the page's default (3 seeds)",
                f"{page:.2f} s, {page_cpu:.2f} CPU s (5 seeds: {five:.2f} s)",
                BEFORE["sweep_page"], f"<= 2 s; {_load()}",
            )
        )  # fmt: skip
        finetune_row(cli_main, row)
        goals, goals_cpu = cli_seconds(cli_main, ["goals", "--out", out])
        print(
            row.format(
                "goals (default), in this process", f"{goals:.2f} s, {goals_cpu:.2f} CPU s", BEFORE["goals"],
                f"keep; {_load()}",
            )
        )  # fmt: skip
        with tempfile.TemporaryDirectory(prefix="rlinf-numba-") as cache:
            cold_import, cold = first_chunk(cache)
            _, warm = first_chunk(cache)
        print(
            row.format(
                "fresh process: first chunk, empty numba cache (then warm)",
                f"{cold:.2f} s ({warm:.2f} s warm; import {cold_import:.2f} s)",
                BEFORE["cold_start"],
                "Start -> moving curve <= 1.5 s: bench/startup.py",
            )
        )
    print(
        "README's install step (python -m rlinf.core.warmup) builds the cache, and without it the server compiles the "
        f"kernel as it starts; Start -> moving curve in chromium (before, issue 26: {BEFORE['cold_start']}):"
    )
    for line in startup_lines():
        print(f"  {line}")


def finetune_row(cli_main: Command, row: str = "{:<58}{:<44}{:<40}{}") -> None:
    """Issue 26's fine-tuning row: ``finetune --goal all`` (the page's default: 2 blocks of 8 seeds,
    the scratch arm) as a fresh process, start-up included, and in this process."""
    with tempfile.TemporaryDirectory(prefix="rlinf-bench-") as workdir:
        out = os.path.join(workdir, "f.csv")
        argv = ["finetune", "--goal", "all", "--out", out]
        fresh = []
        for _ in range(3):
            t0 = time.perf_counter()
            subprocess.run([sys.executable, "-m", "rlinf", *argv], capture_output=True, check=True, timeout=600)
            fresh.append(time.perf_counter() - t0)
        here, cpu = cli_seconds(cli_main, argv)
    print(
        row.format(
            "finetune --goal all, the page's default (fresh process)",
            f"{min(fresh):.2f} s (in-process {here:.2f} s, {cpu:.2f} CPU s)", BEFORE["finetune"], f"<= 3 s; {_load()}",
        )
    )  # fmt: skip


def _load() -> str:
    one, five, _ = os.getloadavg()
    return f"load {one:.2f}/{five:.2f}"
