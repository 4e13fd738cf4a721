"""sbx's SAC timed on rlinf's multi-goal world, run by :mod:`bench.deep_sbx` with the benchmark's
own venv's Python (sbx-rl, Stable-Baselines3, torch), never the app's. Prints one JSON line.

It imports nothing of rlinf's package (whose dependencies that venv lacks): the gymnasium env is
loaded from its file, ``rlinf/deep/multigoal_env.py``, which needs only numpy and gymnasium.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import sys
import time
from pathlib import Path

ENV_FILE = Path(__file__).resolve().parents[1] / "rlinf" / "deep" / "multigoal_env.py"


def multigoal_env():
    """rlinf/MultiGoalContinuous-v0 (30-step cap), from its file."""
    import gymnasium as gym

    spec = importlib.util.spec_from_file_location("multigoal_env", ENV_FILE)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return gym.wrappers.TimeLimit(module.MultiGoalContinuousEnv(), module.MAX_STEPS)


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("--updates", type=int, required=True, help="gradient updates per timed call")
    p.add_argument("--loop-steps", type=int, required=True, help="env steps of the timed learn() loop")
    p.add_argument("--batch", type=int, required=True)
    p.add_argument("--hidden", type=int, required=True)
    args = p.parse_args()

    import jax
    import sbx
    from sbx import SAC

    warm = max(args.batch, 1_000)
    model = SAC(
        "MlpPolicy", multigoal_env(), learning_rate=1e-3, buffer_size=50_000, learning_starts=warm,
        batch_size=args.batch, train_freq=1, gradient_steps=1, policy_kwargs={"net_arch": [args.hidden, args.hidden]},
        seed=0, verbose=0,
    )  # fmt: skip
    started = time.perf_counter()
    model.learn(total_timesteps=warm + 10)  # fills the replay, compiles the update of one gradient step
    fill = time.perf_counter() - started

    # Pure updates: sbx's own jitted train(), which samples the replay (numpy) once for all
    # ``gradient_steps`` and runs them in one compiled loop. First call compiles that shape.
    started = time.perf_counter()
    model.train(gradient_steps=args.updates, batch_size=args.batch)
    jax.block_until_ready(model.policy.actor_state.params)
    compile_train = time.perf_counter() - started
    started, cpu = time.perf_counter(), time.process_time()
    model.train(gradient_steps=args.updates, batch_size=args.batch)
    jax.block_until_ready(model.policy.actor_state.params)
    updates_per_s = args.updates / (time.perf_counter() - started)
    updates_per_cpu_s = args.updates / (time.process_time() - cpu)

    # The training loop as a user runs it: one env step (python) and one update per step.
    started = time.perf_counter()
    model.learn(total_timesteps=args.loop_steps, reset_num_timesteps=False)
    loop_per_s = args.loop_steps / (time.perf_counter() - started)
    print(json.dumps({
        "updates_per_s": updates_per_s, "updates_per_cpu_s": updates_per_cpu_s, "loop_steps_per_s": loop_per_s,
        "compile_s": compile_train,
        "fill_s": fill, "jax": jax.__version__, "sbx": sbx.__version__,
        "python": sys.version.split()[0],
    }))  # fmt: skip


if __name__ == "__main__":
    main()
