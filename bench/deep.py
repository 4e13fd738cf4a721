"""``python -m bench.deep``: SAC gradient updates per second and env steps per second of the
vectorised multi-goal world, on this machine, with the load average beside them (the machine is
shared: a figure without its load means little).

    updates/s   SAC with 2×64 networks and batch 256 (the issue's reference shape), one env step and
                one gradient update per iteration, jitted as one scan, for 1 seed and for K seeds
                vmapped (seed-updates/s); the compile is timed apart.
    env steps/s the JAX twin of rlinf/MultiGoalContinuous-v0, ``jax.vmap`` over N envs, scanned.

sbx (Stable-Baselines-Jax) side by side, one core each: :mod:`bench.deep_sbx`
(``python -m bench --deep``), which builds its own venv for sbx.
"""

from __future__ import annotations

import argparse
import os
import time

import jax

from rlinf.deep import driver, sac
from rlinf.deep.continuous import Config
from rlinf.deep.multigoal_jax import MultiGoal


def sac_updates(seeds: int, iterations: int, batch: int, hidden: int) -> tuple[float, float]:
    """(compile seconds, seed-updates per second) of SAC's scan after its buffer is filled."""
    cfg = Config(steps=iterations, num_envs=1, batch_size=batch, hidden=(hidden, hidden), learning_starts=batch)
    init, run, _ = sac.make(MultiGoal(), cfg)
    carry = jax.jit(jax.vmap(init))(driver.seed_keys(range(seeds)))
    step = jax.jit(jax.vmap(lambda c: run(c, iterations)))
    started = time.perf_counter()
    carry, _ = jax.block_until_ready(step(carry))  # compile + fill the buffer + first updates
    compiled = time.perf_counter() - started
    started = time.perf_counter()
    carry, _ = jax.block_until_ready(step(carry))
    return compiled, seeds * iterations / (time.perf_counter() - started)


def env_steps(envs: int, steps: int) -> float:
    world = MultiGoal()

    @jax.jit
    def roll(key):
        states, _ = jax.vmap(world.reset)(jax.random.split(key, envs))

        def one(states, k):
            action = jax.random.uniform(k, (envs, 2), minval=-1.0, maxval=1.0)
            states, out = jax.vmap(world.step)(states, action)
            return states, out.reward.sum()

        return jax.lax.scan(one, states, jax.random.split(key, steps))[1].sum()

    jax.block_until_ready(roll(jax.random.key(0)))
    started = time.perf_counter()
    jax.block_until_ready(roll(jax.random.key(1)))
    return envs * steps / (time.perf_counter() - started)


def main() -> None:
    p = argparse.ArgumentParser(prog="python -m bench.deep", description=__doc__.splitlines()[0])
    p.add_argument("--iterations", type=int, default=2_000, help="updates per timed scan (default 2000)")
    p.add_argument("--seeds", type=int, default=8, help="K, seeds vmapped in the second figure (default 8)")
    p.add_argument("--batch", type=int, default=256)
    p.add_argument("--hidden", type=int, default=64)
    args = p.parse_args()
    print(f"load average before: {' '.join(f'{x:.2f}' for x in os.getloadavg())}; cpus: {os.cpu_count()}")
    for seeds in (1, args.seeds):
        compiled, rate = sac_updates(seeds, args.iterations, args.batch, args.hidden)
        print(f"SAC {seeds:>3} seed(s), batch {args.batch}, 2x{args.hidden}: {rate:8.0f} seed-updates/s "
              f"(compile + first scan {compiled:.1f} s)")  # fmt: skip
    for envs in (1, 1024):
        print(f"multi-goal env, {envs:>4} vmapped: {env_steps(envs, 1000 if envs > 1 else 20_000):12.0f} env steps/s")
    print(f"load average after: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")


if __name__ == "__main__":
    main()
