"""The study's appendix code, ``q_learning`` and ``soft_q_learning``, ported once: line by line as
printed, on gymnasium's API (reset() returns (state, info), step() returns (state, reward,
terminated, truncated, info); CliffWalking-v1 registers no time limit, so ``done`` is the study's
``done``; tqdm is left out). It steps a real env from Python once per step and draws from
``np.random``'s global stream, as printed. tests/core/test_as_printed.py checks the kernels' as-printed
mode against it; ``rlinf bench`` times it (the "vs the study" column).
"""

from __future__ import annotations

import numpy as np


def q_learning(env, alpha=1.0, gamma=0.99, episodes=200, max_epsilon=1.0, min_epsilon=0.1, descent_ratio=0.01):
    q_table = np.zeros((env.observation_space.n, env.action_space.n))
    acc_rewards = []
    for e in range(episodes):
        epsilon = max(max_epsilon - e * descent_ratio, min_epsilon)
        state, _ = env.reset()
        acc_rewards.append(0.0)
        t = 0
        while True:
            if np.random.uniform() < epsilon:
                action = np.random.choice(env.action_space.n)
            else:
                action = np.argmax(q_table[state])
            next_state, reward, done, _, _ = env.step(action)
            acc_rewards[-1] += reward
            v = np.max(q_table[next_state])
            q_table[state][action] += alpha * (reward + gamma * v - q_table[state][action])
            state = next_state
            t += 1
            if done:
                break
    return q_table, acc_rewards


def soft_q_learning(
    env, alpha=1.0, gamma=0.99, episodes=200, max_epsilon=1.0, min_epsilon=0.1, descent_ratio=0.01, beta=1
):
    q_table = np.zeros((env.observation_space.n, env.action_space.n))
    acc_rewards = []
    for e in range(episodes):
        epsilon = max(max_epsilon - e * descent_ratio, min_epsilon)
        state, _ = env.reset()
        acc_rewards.append(0.0)
        t = 0
        while True:
            if np.random.uniform() < epsilon:
                action = np.random.choice(env.action_space.n)
            else:
                v = np.log(np.sum(np.exp(q_table[state])))
                action = np.random.choice(env.action_space.n, p=np.exp(q_table[state] - v))
            next_state, reward, done, _, _ = env.step(action)
            acc_rewards[-1] += reward
            v = np.log(np.sum(np.exp(q_table[next_state])))
            q_table[state][action] += alpha * (beta * reward + gamma * v - q_table[state][action])
            state = next_state
            t += 1
            if done:
                break
    return q_table, acc_rewards
