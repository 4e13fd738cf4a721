"""``python -m bench --deep`` (or ``python -m bench.deep_sbx``): rlinf's SAC beside sbx's
(Stable-Baselines-Jax) on one core, in one run, with the load average beside every figure.

    updates/s     gradient updates per second (wall clock, and per CPU-second of the process:
                  the machine is shared, and CPU time is what another job's load disturbs least);
                  2×H networks (actor and twin critics), batch B,
                  the temperature tuned (sbx's default), a filled replay, each update sampling
                  its batch and nothing between updates: rlinf's jitted scan of ``sac.rule``'s
                  update and sbx's own jitted ``train(gradient_steps=N)``; the ratio rlinf / sbx
                  is the issue's goal (≥ 1.0).
    loop steps/s  the whole training loop, one env step and one update per step: rlinf's scan
                  against sbx's ``learn()`` on rlinf/MultiGoalContinuous-v0 (a gymnasium env).
    env steps/s   rlinf's JAX multi-goal world, ``jax.vmap`` over N envs, scanned.

Each side runs in a process of its own pinned to core 0 (``taskset -c 0``) with XLA held to one
thread, so "per core" is literal. sbx runs in the benchmark's own venv
(``~/.cache/rlinf-bench/sbx-venv``, built here once with ``sbx-rl``, Stable-Baselines3 and
torch: minutes, a few GB), never in the app's venv or its requirements.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

SBX_PIN = "sbx-rl==0.28.0"
VENV = Path(os.environ.get("RLINF_BENCH_CACHE", Path.home() / ".cache" / "rlinf-bench")) / "sbx-venv"
ONE_THREAD = "--xla_cpu_multi_thread_eigen=false intra_op_parallelism_threads=1"
HERE = Path(__file__).resolve().parent


def load() -> str:
    return " ".join(f"{x:.2f}" for x in os.getloadavg())


def sbx_python() -> Path:
    """The benchmark venv's interpreter, building the venv first if it is missing (into a
    temporary folder renamed when complete, so a broken build is never taken for a ready one)."""
    python = VENV / "bin" / "python"
    if python.exists():
        return python
    tmp = VENV.with_name(VENV.name + ".tmp")
    shutil.rmtree(tmp, ignore_errors=True)
    print(f"building {VENV} with {SBX_PIN} (once; pulls Stable-Baselines3 and torch)...", file=sys.stderr)
    subprocess.run([sys.executable, "-m", "venv", str(tmp)], check=True)
    subprocess.run([str(tmp / "bin" / "python"), "-m", "pip", "install", "-q", SBX_PIN], check=True)
    tmp.rename(VENV)
    return python


def pinned(argv: list[str]) -> dict:
    """Run ``argv`` on core 0 with one XLA thread; its last stdout line as JSON."""
    env = {**os.environ, "XLA_FLAGS": ONE_THREAD, "OMP_NUM_THREADS": "1", "JAX_PLATFORMS": "cpu"}
    taskset = ["taskset", "-c", "0"] if shutil.which("taskset") else []
    out = subprocess.run([*taskset, *argv], check=True, capture_output=True, text=True, env=env, cwd=HERE.parent)
    return json.loads(out.stdout.strip().splitlines()[-1])


def pure_updates(update, carry, updates: int, batch: int) -> tuple[float, float]:
    """Gradient updates per second (wall, CPU) of SAC's jitted update alone on the filled replay,
    each sampling its batch, as sbx's ``train(gradient_steps=N)`` does: no env step between them."""
    import jax

    from rlinf.deep import replay

    def one(c, key):
        k_sample, k_rule = jax.random.split(key)
        return update(c, replay.sample(c.buffer, k_sample, batch), k_rule), None

    keys = jax.random.split(jax.random.key(1), updates)
    many = jax.jit(jax.vmap(lambda c, k: jax.lax.scan(one, c, k)[0], in_axes=(0, None)))
    jax.block_until_ready(many(carry, keys))  # compiles
    started, cpu = time.perf_counter(), time.process_time()
    jax.block_until_ready(many(carry, keys))
    return updates / (time.perf_counter() - started), updates / (time.process_time() - cpu)


def rlinf_worker(updates: int, batch: int, hidden: int, envs: int) -> dict:
    """rlinf's side, in this process (called pinned, through ``--worker``)."""
    import jax

    from bench.deep import env_steps
    from rlinf.deep import driver, sac
    from rlinf.deep.continuous import Config
    from rlinf.deep.multigoal_jax import MultiGoal

    cfg = Config(
        steps=updates, num_envs=1, batch_size=batch, hidden=(hidden, hidden), learning_starts=max(batch, 1_000),
        autotune=True,
    )  # fmt: skip
    init, run, _ = sac.make(MultiGoal(), cfg)
    carry = jax.jit(jax.vmap(init))(driver.seed_keys([0]))
    step = jax.jit(jax.vmap(lambda c: run(c, updates)))
    started = time.perf_counter()
    carry, _ = jax.block_until_ready(step(carry))  # compiles; fills the replay; first updates
    compile_s = time.perf_counter() - started
    started, cpu = time.perf_counter(), time.process_time()
    carry, _ = jax.block_until_ready(step(carry))
    rate = updates / (time.perf_counter() - started)
    loop_cpu = updates / (time.process_time() - cpu)
    pure_wall, pure_cpu = pure_updates(sac.rule(MultiGoal(), cfg)[1], carry, updates, batch)
    return {
        "updates_per_s": pure_wall, "updates_per_cpu_s": pure_cpu, "loop_steps_per_s": rate,
        "loop_steps_per_cpu_s": loop_cpu, "compile_s": compile_s,
        "env_steps_per_s": env_steps(envs, 1_000), "jax": jax.__version__,
    }  # fmt: skip


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m bench.deep_sbx", description=__doc__.splitlines()[0])
    p.add_argument("--updates", type=int, default=3_000, help="gradient updates per timed call (default 3000)")
    p.add_argument("--loop-steps", type=int, default=3_000, help="env steps of sbx's timed learn() (default 3000)")
    p.add_argument("--batch", type=int, default=256, help="replay rows per update (default 256)")
    p.add_argument("--hidden", type=int, default=64, help="units in each of the 2 layers (default 64)")
    p.add_argument("--envs", type=int, default=1_024, help="vmapped envs of the env figure (default 1024)")
    p.add_argument("--rounds", type=int, default=3, help="alternating rlinf/sbx rounds; the best of each (default 3)")
    p.add_argument("--worker", choices=("rlinf",), help=argparse.SUPPRESS)
    args = p.parse_args(argv)
    if args.worker:
        print(json.dumps(rlinf_worker(args.updates, args.batch, args.hidden, args.envs)))
        return 0
    python = sbx_python()
    shape = ["--updates", str(args.updates), "--batch", str(args.batch), "--hidden", str(args.hidden)]
    rlinf_argv = [sys.executable, "-m", "bench.deep_sbx", "--worker", "rlinf", "--envs", str(args.envs), *shape]
    sbx_argv = [str(python), str(HERE / "_sbx_worker.py"), "--loop-steps", str(args.loop_steps), *shape]
    print(f"SAC, 2x{args.hidden} actor and twin critics, batch {args.batch}, tuned temperature, one core "
          f"(taskset -c 0, one XLA thread); cpus {os.cpu_count()}")  # fmt: skip
    best: dict[str, dict] = {}
    for r in range(args.rounds):
        for name, cmd in (("rlinf", rlinf_argv), ("sbx", sbx_argv)):
            before = load()
            got = pinned(cmd)
            got["load"] = f"{before} -> {load()}"
            print(f"  round {r + 1} {name:5}: {got['updates_per_s']:6.0f} updates/s wall, "
                  f"{got['updates_per_cpu_s']:6.0f} per CPU-second, {got['loop_steps_per_s']:6.0f} loop steps/s "
                  f"(compile {got['compile_s']:.1f} s; jax {got['jax']}; load {got['load']})")  # fmt: skip
            if name not in best or got["updates_per_cpu_s"] > best[name]["updates_per_cpu_s"]:
                best[name] = got
    mine, theirs = best["rlinf"], best["sbx"]
    for what, key in (("wall", "updates_per_s"), ("CPU time", "updates_per_cpu_s")):
        print(f"SAC updates/s per core ({what}, best round by CPU time): rlinf {mine[key]:.0f}, sbx {theirs[key]:.0f} "
              f"(sbx {theirs['sbx']}): ratio {mine[key] / theirs[key]:.2f}x")  # fmt: skip
    ratio = mine["loop_steps_per_s"] / theirs["loop_steps_per_s"]
    print(
        f"training loop steps/s per core: rlinf {mine['loop_steps_per_s']:.0f}, sbx learn() "
        f"{theirs['loop_steps_per_s']:.0f}: ratio {ratio:.2f}x"
    )
    print(f"rlinf multi-goal env, {args.envs} vmapped, one core: {mine['env_steps_per_s']:,.0f} env steps/s")
    print(f"load average now: {load()}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
