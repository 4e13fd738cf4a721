"""``python -m rlinf bench``: agent-steps per second of each kernel beside the study's own loop.

The study's appendix code, as printed, steps gymnasium's env from Python once per step; it is
reproduced here (on gymnasium's current API, uncapped like the study) and timed in the same process.
"""

from __future__ import annotations

import os
import time

import gymnasium as gym
import numpy as np

from rlinf.algorithms import AgentState, train_chunk
from rlinf.config import ALGOS, TrainConfig
from rlinf.training import build_world, hyper_of

ENV = "CliffWalking-v1"


def kernel_rate(algo: str, n_seeds: int, episodes: int, *, parallel: bool, repeats: int = 3) -> float:
    """Best agent-steps/s over ``repeats`` trainings of ``n_seeds`` seeds.

    ``parallel`` trains the seeds in one call (spread over the cores); otherwise one seed after
    another on the calling thread, i.e. one core.
    """
    config = TrainConfig(env=ENV, algo=algo, episodes=episodes)
    mdp = build_world(config)
    hyper = hyper_of(config, mdp)
    train_chunk(mdp, AgentState.fresh(mdp, [0]), hyper, 2)  # compile / load the cache
    best = 0.0
    for r in range(repeats):
        seeds = [1000 * r + s for s in range(n_seeds)]
        t0 = time.perf_counter()
        if parallel:
            steps = train_chunk(mdp, AgentState.fresh(mdp, seeds), hyper, episodes).steps
        else:
            steps = sum(train_chunk(mdp, AgentState.fresh(mdp, [s]), hyper, episodes).steps for s in seeds)
        best = max(best, steps / (time.perf_counter() - t0))
    return best


def study_rate(soft: bool, budget_s: float = 3.0, beta: float = 1.0) -> float:
    """Steps/s of the study's q_learning / soft_q_learning loop as printed (per-step env.step)."""
    env = gym.make(ENV)
    alpha, gamma, max_eps, min_eps, ratio = 0.8, 0.95, 0.9, 0.1, 0.001
    q_table = np.zeros((env.observation_space.n, env.action_space.n))
    steps, e = 0, 0
    t0 = time.perf_counter()
    while time.perf_counter() - t0 < budget_s:
        epsilon = max(max_eps - e * ratio, min_eps)
        state, _ = env.reset()
        while True:  # no cap, as printed: soft at β = 1 does end (longest of 30 seeds x 1000: 45,479 steps)
            if np.random.uniform() < epsilon:
                action = np.random.choice(env.action_space.n)
            elif soft:
                v = np.log(np.sum(np.exp(q_table[state])))
                action = np.random.choice(env.action_space.n, p=np.exp(q_table[state] - v))
            else:
                action = np.argmax(q_table[state])
            next_state, reward, done, _, _ = env.step(action)
            if soft:
                v = np.log(np.sum(np.exp(q_table[next_state])))
                q_table[state][action] += alpha * (beta * reward + gamma * v - q_table[state][action])
            else:
                v = np.max(q_table[next_state])
                q_table[state][action] += alpha * (reward + gamma * v - q_table[state][action])
            state = next_state
            steps += 1
            if done:
                break
        e += 1
    return steps / (time.perf_counter() - t0)


def main(episodes: int = 1000, seeds: int = 8, budget_s: float = 3.0) -> None:
    """Print the table: per algorithm, 1-core and all-core rates over ``seeds`` seeds, and the
    1-core rate's ratio to the study's loop (q and the hard baselines against the study's
    q_learning, soft against its soft_q_learning)."""
    cores = os.cpu_count() or 1
    print(f"rlinf bench on {ENV}: {episodes} episodes per seed, study defaults "
          f"(alpha 0.8, gamma 0.95, eps 0.9->0.1 by 0.001, beta 1), {cores} cores")  # fmt: skip
    study = {"q": study_rate(False, budget_s), "soft": study_rate(True, budget_s)}
    print(f"study as printed (python loop over env.step): q {study['q']:,.0f} steps/s, "
          f"soft {study['soft']:,.0f} steps/s")  # fmt: skip
    print(f"{'algo':<16}{'1 core steps/s':>16}{f'{cores} cores steps/s':>18}{'multi/1':>9}{'vs study':>10}")
    for algo in ALGOS:
        one = kernel_rate(algo, seeds, episodes, parallel=False)
        many = kernel_rate(algo, seeds, episodes, parallel=True)
        ref = study["soft" if algo == "soft" else "q"]
        print(f"{algo:<16}{one:>16,.0f}{many:>18,.0f}{many / one:>8.2f}x{one / ref:>9.0f}x")
    print("targets: q >= 10,000,000 and soft >= 5,000,000 steps/s on one core; >= 100x the study")
