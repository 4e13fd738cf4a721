"""Fig. 4.2, deep and small: are soft-pretrained Q-networks easier to fine-tune?

Soft DQN and DQN pretrain on the discrete multi-goal world with all four goals paying (every seed
of every block in one vmapped program). Each pretrained network, and a fresh one (scratch), is
then fine-tuned by the *same* learner (each of ``fine_tuners`` in turn, constant ε) on a variant
where only the east goal exists (``MultiGoal(only_goal=0)``: the other three neither end the
episode nor pay, and the distance cost is to east), so the arms differ in their start only.
Fixing the goal loses nothing: the world is symmetric and which goal a hard agent committed to
is the seed's chance. Every ``eval_every`` vector steps the policy without exploration (greedy,
or softmax(β·Q)) is rolled out from the start; a run has *reached and held* when at least
``threshold`` of those rollouts end at east at ``hold`` evaluations in a row. Its score is the
env steps taken by the first of them (the training episodes finished by then are reported too):
a deep budget is in steps, and episodes differ in length between arms, so an episode count
censored at each run's own total would depend on the arm. Runs that never hold are censored at
the budget + 1 step, never dropped.

The unit is the pretrained seed: d = steps(hard-pretrained) − steps(soft-pretrained) (positive:
soft fine-tunes faster), and each pretraining against scratch, each through
:func:`rlinf.study.replication.replicated`, as the tabular fine-tuning verdict does.
"""

from __future__ import annotations

import functools
import math
import time
from collections.abc import Callable

import jax
import numpy as np

from rlinf.deep import driver, learners
from rlinf.deep.cells import run_cells
from rlinf.deep.multigoal_jax import MultiGoal
from rlinf.deep.settings import FinetuneSettings as Settings
from rlinf.study.finetune_verdict import FASTER, VS_SCRATCH
from rlinf.study.replication import replicated, seed_blocks

ARMS = ("hard-pretrained", "soft-pretrained", "scratch")
TARGET_GOAL = 0
"""East: the one goal that pays while fine-tuning."""
EVAL_STREAM = 9_000_011


def first_held(shares: np.ndarray, threshold: float, hold: int) -> np.ndarray:
    """int[seeds]: index of the first evaluation that starts ``hold`` in a row at or above
    ``threshold`` (shares[seeds, evaluations]); −1 where none does."""
    good = shares >= threshold
    out = np.full(shares.shape[0], -1)
    for s in range(shares.shape[0]):
        for e in range(shares.shape[1] - hold + 1):
            if good[s, e : e + hold].all():
                out[s] = e
                break
    return out


@functools.cache
def _pretrainer(algo: str, settings: Settings) -> learners.Learner:
    """Kept per (algo, settings), so every seed block shares one compile."""
    cfg = learners.config(algo, steps=settings.pretrain_steps, beta=settings.beta, num_envs=8, batch_size=64)
    return learners.build(algo, MultiGoal(discrete=True), cfg)


@functools.cache
def _fine_tuner(fine_tuner: str, settings: Settings) -> tuple[learners.Learner, Callable]:
    """The fine-tuning learner and its jitted evaluation rollouts, kept like :func:`_pretrainer`."""
    cfg = learners.config(
        fine_tuner, steps=settings.finetune_steps, num_envs=8, batch_size=64, learning_starts=500,
        eps_start=settings.epsilon, eps_end=settings.epsilon, beta=settings.beta,
    )  # fmt: skip
    learner = learners.build(fine_tuner, MultiGoal(discrete=True, only_goal=TARGET_GOAL), cfg)
    return learner, learners.rollout_fn(learner, settings.rollouts)


def _pretrain(algo: str, seeds: list[int], settings: Settings, progress) -> object:
    learner = _pretrainer(algo, settings)
    label = f"pretrain {algo} seeds {seeds[0]}-{seeds[-1]}"
    tick = (lambda done, *_: progress(label, done, learner.iterations) or True) if progress else None
    carry, _ = driver.train(learner.init, learner.run, seeds, learner.iterations, chunk=500, on_chunk=tick)
    return carry.params


def _finetune(
    fine_tuner: str, start_params, seeds: list[int], settings: Settings, name: str, progress
) -> dict[str, np.ndarray]:
    """Per seed: env steps and training episodes to reach and hold (censored: budget + 1 step), and
    whether it never held."""
    learner, roll = _fine_tuner(fine_tuner, settings)
    cfg = learner.cfg
    carry = jax.jit(jax.vmap(learner.init))(driver.seed_keys([s + EVAL_STREAM for s in seeds]))
    if start_params is not None:
        carry = carry._replace(params=start_params, target=start_params)
    shares, episodes, steps = [], [], []
    finished = np.zeros(len(seeds))

    def on_chunk(done, c, log):
        finished[:] += log.done.sum(axis=(1, 2))
        goal, _ = roll(c, jax.random.key(EVAL_STREAM + done))
        shares.append((np.asarray(goal) == TARGET_GOAL).mean(axis=1))
        episodes.append(finished.copy())
        steps.append(done * cfg.num_envs)
        if progress:
            progress(f"finetune {name} by {fine_tuner} seeds {seeds[0]}-{seeds[-1]}", done, learner.iterations)
        return True

    driver.train(learner.init, learner.run, seeds, learner.iterations, chunk=settings.eval_every,
                 on_chunk=on_chunk, carry=carry)  # fmt: skip
    shares_a, episodes_a = np.stack(shares, axis=1), np.stack(episodes, axis=1)
    first = first_held(shares_a, settings.threshold, settings.hold)
    held = first >= 0
    at = np.maximum(first, 0)
    return {
        "steps": np.where(held, np.asarray(steps, dtype=np.float64)[at], cfg.iterations * cfg.num_envs + 1),
        "episodes": np.where(held, episodes_a[np.arange(len(seeds)), at], np.nan),
        "never": ~held,
    }


def block_runs(settings: Settings, seeds: list[int], progress=None) -> dict[tuple[str, str], dict[str, np.ndarray]]:
    """One seed block's cell: both pretrainings, then every (fine-tuner, arm) run of its seeds."""
    hard, soft = (_pretrain(algo, seeds, settings, progress) for algo in ("dqn", "soft-dqn"))
    starts = {"hard-pretrained": hard, "soft-pretrained": soft, "scratch": None}
    jobs = [(tuner, arm) for tuner in settings.fine_tuners for arm in ARMS]
    return {j: _finetune(j[0], starts[j[1]], seeds, settings, j[1], progress) for j in jobs}


def _cell(cell: tuple[Settings, list[int]]) -> dict:
    return block_runs(*cell)


def run(
    settings: Settings, progress: Callable[[str, int, int], None] | None = None, ray_address: str | None = None
) -> dict:
    """The study as JSON-ready data (``rlinf deep finetune --json``): one cell per seed block, two
    at a time here or as Ray tasks at ``ray_address``, the same numbers either way."""
    started = time.perf_counter()
    blocks = [list(b) for b in seed_blocks(settings.first_seed, settings.seeds, settings.blocks)]
    seeds = [s for block in blocks for s in block]
    cells = [(settings, block) for block in blocks]
    if ray_address is None:
        parts = run_cells(lambda c: block_runs(*c, progress), cells)
    else:
        parts = run_cells(_cell, cells, ray_address)
    ran = {j: {k: np.concatenate([p[j][k] for p in parts]) for k in parts[0][j]} for j in parts[0]}
    report: dict = {"settings": settings.__dict__, "target_goal": "east", "fine_tuners": {}}
    for fine_tuner in settings.fine_tuners:
        runs = {arm: ran[(fine_tuner, arm)] for arm in ARMS}

        def tested(a: str, b: str, words: tuple[str, str], runs=runs) -> dict:
            d = runs[b]["steps"] - runs[a]["steps"]  # positive: arm a needed fewer steps
            index = {s: i for i, s in enumerate(seeds)}
            v = replicated([(list(block), d[[index[s] for s in block]]) for block in blocks], *words)
            return {k: (None if isinstance(x, float) and math.isnan(x) else x) for k, x in v.as_dict().items()}

        report["fine_tuners"][fine_tuner] = {
            "arms": {
                arm: {
                    "median_steps": float(np.median(runs[arm]["steps"])),
                    "never_held": int(runs[arm]["never"].sum()),
                    "steps": [float(x) for x in runs[arm]["steps"]],
                    "episodes": [None if math.isnan(x) else float(x) for x in runs[arm]["episodes"]],
                }
                for arm in ARMS
            },
            "verdict": tested("soft-pretrained", "hard-pretrained", FASTER),
            "vs_scratch": {arm: tested(arm, "scratch", VS_SCRATCH) for arm in ("hard-pretrained", "soft-pretrained")},
        }
    report["seconds"] = round(time.perf_counter() - started, 1)
    return report
