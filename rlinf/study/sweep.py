"""β sweeps: soft Q-learning trained over seeds at each β, beside the exact soft-optimal policy.

The study's "reducing to hard optimality (by increasing the magnitude of the rewards)" seen
as a curve: final return, episode length and policy entropy of soft Q against β, with the
hard Q-learning level (trained on the same seeds) and the exact hard level drawn in.
``theory_curve`` is the training-free half: the exact soft policy's expected length and
return against β (for either terminal convention), and ``step_balance`` is the heuristic for
why small β wanders (log|A| of entropy per uniform step against a step cost of β) — a
heuristic only: the soft-optimal policy is not uniform, and ``steepest_fall`` shows where the
exact length really drops.

Sweep CSV, columns ``SWEEP_COLUMNS`` (a public contract: keep it stable). One row per β with
``algo`` = soft, then one row for the hard reference with ``algo`` = q and ``beta`` empty:

    env, algo, beta      gymnasium id; soft or q; the reward scale β (empty on the q row)
    gamma, alpha         discount (training and exact solution) and step size
    seeds, episodes      seeds trained (seed, seed+1, ...) and episodes per seed
    tail                 a seed's final value is its mean over its last ``tail`` episodes
    band                 what the _lo/_hi columns are across seeds: ci95, sem or std
    max_steps            the step cap per training episode
    return_mean/lo/hi    final undiscounted return per episode: mean over seeds and band
    length_mean/lo/hi    final episode length in steps
    entropy_mean/lo/hi   final mean entropy (nats) of the policy without exploration per step
    truncated            fraction of the tail episodes cut at the step cap (mean over seeds)
    exact_return         expected undiscounted return of the exact policy (soft value iteration
                         at β; value iteration on the q row); empty if it never ends
    exact_length         its expected episode length; empty if it never ends
    exact_entropy        its mean policy entropy (nats), weighted by expected visits; empty if
                         it never ends
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from rlinf.core import stats
from rlinf.core.algorithms import AgentState
from rlinf.core.blocks import train_blocks
from rlinf.core.cancel import Cancelled
from rlinf.core.config import ConfigError, TrainConfig
from rlinf.core.exact import Evaluation, SolverError, evaluate, solve
from rlinf.core.history import SEED_FIELDS, History
from rlinf.core.mdp import TabularMDP, compile_env
from rlinf.core.progress import Progress, advance
from rlinf.core.training import TrainingRun, build_mdp, hyper_of
from rlinf.study.distributed import train_histories

METRICS = ("return", "length", "entropy")
"""What is measured at the end of training, per seed."""
SWEEP_COLUMNS = (
    "env",
    "algo",
    "beta",
    "gamma",
    "alpha",
    "seeds",
    "episodes",
    "tail",
    "band",
    "max_steps",
    "return_mean",
    "return_lo",
    "return_hi",
    "length_mean",
    "length_lo",
    "length_hi",
    "entropy_mean",
    "entropy_lo",
    "entropy_hi",
    "truncated",
    "exact_return",
    "exact_length",
    "exact_entropy",
)
THEORY_COLUMNS = ("beta", "expected_return", "expected_length", "mean_entropy", "v_start")
"""``theory_curve`` columns; ``v_start`` is V(start)/β (reward units). The expectations (entropy
weighted by expected visits) are NaN where the policy is not certified to end."""
DEFAULT_BETAS = (0.1, 0.3, 1.0, 3.0, 10.0, 30.0, 100.0)
THEORY_BETAS = tuple(float(b) for b in np.geomspace(0.1, 100, 31))
"""The theory page's log grid of exact solutions (31 soft value iterations)."""
MAX_BETAS = 30
"""Most βs one sweep takes: each is a training of every seed and an exact solve."""
CHUNK_EPISODES = 50
"""Episodes per training chunk of a sweep trained here (bit for bit one long call)."""
_HISTORY_FIELD = {"return": "returns", "length": "lengths", "entropy": "entropy"}


class SweepCancelled(Cancelled):
    """The sweep's cancel flag was set: it stopped in the middle of a training; nothing is kept."""


@dataclass(frozen=True)
class SweepResult:
    """Per-seed final values of soft Q at each β, the hard Q-learning reference, exact levels."""

    env: str
    betas: np.ndarray
    """float[B], in the order given."""
    base: TrainConfig
    """The shared training settings (algo and β are set per row)."""
    tail: int
    band: str
    max_steps: int
    final: dict[str, np.ndarray]
    """metric -> float[seeds, B]: each seed's mean over its last ``tail`` episodes."""
    truncated: np.ndarray
    """float[seeds, B]: fraction of those episodes cut at the step cap."""
    hard_final: dict[str, np.ndarray]
    """metric -> float[seeds]: the same for hard Q-learning."""
    hard_truncated: np.ndarray
    exact: dict[str, np.ndarray]
    """metric -> float[B]: the exact soft policy's expectation (NaN if it never ends)."""
    exact_hard: dict[str, float]
    """metric -> the exact hard (value-iteration) policy's expectation."""
    capped: int = 0
    """Episodes (all trainings, all episodes) cut by the step cap."""

    def summary(self, metric: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(mean, lo, hi)`` over seeds at each β."""
        return stats.band(self.final[metric], self.band)

    def hard_summary(self, metric: str) -> tuple[float, float, float]:
        """``(mean, lo, hi)`` over seeds of hard Q-learning."""
        mean, lo, hi = stats.band(self.hard_final[metric][:, None], self.band)
        return float(mean[0]), float(lo[0]), float(hi[0])

    def first_beta_reaching_hard(self, rel_tol: float = 0.1) -> float | None:
        """The smallest β from which on soft Q's final return is at least hard Q-learning's
        minus ``rel_tol``·|hard| ("from which on": at every larger β of the grid too); None if none."""
        mean = self.summary("return")[0]
        hard = self.hard_summary("return")[0]
        return _first_from_which_on(self.betas, mean >= hard - rel_tol * abs(hard))

    def first_beta_exact_reaching_hard(self, rel_tol: float = 0.01) -> float | None:
        """The same for the exact soft policy's expected return against the exact hard one's."""
        hard = self.exact_hard["return"]
        return _first_from_which_on(self.betas, self.exact["return"] >= hard - rel_tol * abs(hard))

    def to_table(self) -> dict[str, np.ndarray]:
        """SWEEP_COLUMNS as flat columns: one row per β (soft), then the q row."""
        n = len(self.betas) + 1
        cfg = self.base
        table: dict[str, np.ndarray] = {
            "env": np.full(n, self.env, dtype=object),
            "algo": np.array(["soft"] * (n - 1) + ["q"], dtype=object),
            "beta": np.append(self.betas, np.nan),
            "gamma": np.full(n, cfg.gamma),
            "alpha": np.full(n, cfg.alpha),
            "seeds": np.full(n, cfg.seeds),
            "episodes": np.full(n, cfg.episodes),
            "tail": np.full(n, self.tail),
            "band": np.full(n, self.band, dtype=object),
            "max_steps": np.full(n, self.max_steps),
        }
        for metric in METRICS:
            soft, hard = self.summary(metric), self.hard_summary(metric)
            for part, soft_part, hard_part in zip(("mean", "lo", "hi"), soft, hard):
                table[f"{metric}_{part}"] = np.append(soft_part, hard_part)
            table[f"exact_{metric}"] = np.append(self.exact[metric], self.exact_hard[metric])
        table["truncated"] = np.append(self.truncated.mean(axis=0), self.hard_truncated.mean())
        return {c: table[c] for c in SWEEP_COLUMNS}


_BASE = TrainConfig()
"""The training defaults (rlinf.core.config, declared once); a sweep trains five seeds."""


def beta_sweep(
    env: str,
    betas: Sequence[float],
    *,
    seeds: int = 5,
    episodes: int = _BASE.episodes,
    seed: int = _BASE.seed,
    gamma: float = _BASE.gamma,
    alpha: float = _BASE.alpha,
    eps_start: float = _BASE.eps_start,
    eps_end: float = _BASE.eps_end,
    eps_decay: float = _BASE.eps_decay,
    max_steps: int | None = _BASE.max_steps,
    tail: int = 100,
    band: str = "ci95",
    on_progress: Progress | None = None,
    as_printed: bool = False,
    ray_address: str | None = None,
    on_trained: Callable[[TrainingRun], None] | None = None,
    cancel: np.ndarray | None = None,
) -> SweepResult:
    """Train hard Q and soft Q at every β (all seeds of one config in one call), solve each exactly.
    ``as_printed`` trains and solves the study's appendix updates (rlinf.core.algorithms) instead.
    ``ray_address`` trains seed blocks as Ray tasks instead (rlinf.study.distributed): same result.

    ``on_progress(done, total)`` is called after each of the len(betas) + 1 trainings (on Ray:
    after each cell; False: Cancelled); ``on_trained(run)`` once with each (algo, β) config's finished run (a
    ``--save`` stores it). Raises ConfigError (before any training) for bad settings.

    Trained here without ``on_trained``, each config keeps only its seeds' last ``tail``
    episodes (what the result holds), so memory does not grow with the episodes or the βs;
    setting ``cancel[0]`` (uint8[1], from any thread) stops it within about a thousand steps
    with SweepCancelled.
    """
    betas_arr = np.asarray([float(b) for b in betas], dtype=np.float64)
    if betas_arr.size == 0:
        raise ConfigError("give at least one beta")
    if betas_arr.size > MAX_BETAS:
        raise ConfigError(f"a sweep takes at most {MAX_BETAS} betas, got {betas_arr.size}")
    if int(tail) != tail or tail < 1:
        raise ConfigError(f"tail must be a whole number >= 1, got {tail}")
    if band not in stats.BAND_LABELS:
        raise ConfigError(f"unknown band {band!r}: choose one of {', '.join(stats.BAND_LABELS)}")
    base = TrainConfig(
        env=env,
        algo="q",
        episodes=episodes,
        seeds=seeds,
        seed=seed,
        alpha=alpha,
        gamma=gamma,
        eps_start=eps_start,
        eps_end=eps_end,
        eps_decay=eps_decay,
        max_steps=max_steps,
        as_printed=as_printed,
    ).validate()
    soft_configs = [base.with_(algo="soft", beta=float(b)).validate() for b in betas_arr]

    configs = [base, *soft_configs]
    if ray_address is None and on_trained is None:
        summaries = []
        for i, config in enumerate(configs):
            summaries.append(train_final(config, tail, cancel))
            advance(on_progress, i + 1, len(configs))
    else:
        histories = train_histories(configs, ray_address=ray_address, on_progress=on_progress, on_trained=on_trained)
        summaries = [_final(_columns(h), tail) for h in histories]
    mdp = build_mdp(base)
    (hard_final, hard_trunc, capped), *soft = summaries
    finals, truncs = [f for f, _, _ in soft], [t for _, t, _ in soft]
    capped += sum(c for _, _, c in soft)
    exact_soft = []
    for b in betas_arr:
        _check_cancel(cancel)
        exact_soft.append(_exact(mdp, "soft", b, gamma, as_printed))
    exact_hard = _exact(mdp, "hard", 1.0, gamma, as_printed)
    return SweepResult(
        env=env,
        betas=betas_arr,
        base=base,
        tail=int(min(tail, episodes)),
        band=band,
        max_steps=hyper_of(base, mdp).max_steps,
        final={m: np.column_stack([f[m] for f in finals]) for m in METRICS},
        truncated=np.column_stack(truncs),
        hard_final=hard_final,
        hard_truncated=hard_trunc,
        exact={m: np.array([e[m] for e in exact_soft]) for m in METRICS},
        exact_hard=exact_hard,
        capped=capped,
    )


def theory_curve(
    env: str | TabularMDP, betas: Sequence[float], gamma: float = 0.95, *, as_printed: bool = False
) -> dict[str, np.ndarray]:
    """THEORY_COLUMNS of the exact soft-optimal policy at each β (no training; fast).

    ``as_printed``: the fixed point of the study's code, which bootstraps V(terminal) = log|A|
    instead of 0; the policy is then played in the real env (episodes end at the goal)."""
    mdp = compile_env(env) if isinstance(env, str) else env
    rows = {c: np.full(len(betas), np.nan) for c in THEORY_COLUMNS}
    rows["beta"] = np.asarray(betas, dtype=np.float64)
    for i, beta in enumerate(rows["beta"]):
        try:
            sol = solve(mdp, "soft", beta=float(beta), gamma=gamma, as_printed=as_printed)
        except SolverError:
            continue
        rows["v_start"][i] = sol.v_start(mdp) / beta
        ev = evaluate(mdp, sol.pi)
        if ev.expected_length is not None:
            rows["expected_return"][i] = ev.expected_return
            rows["expected_length"][i] = ev.expected_length
            rows["mean_entropy"][i] = ev.mean_entropy
    return rows


def steepest_fall(betas: Sequence[float], lengths: Sequence[float]) -> tuple[float, float, float]:
    """``(β_lo, β_hi, factor)``: the neighbouring grid points (β ascending) between which the
    expected length falls by the largest factor — where a "threshold" would show if there were one."""
    b, n = np.asarray(betas, dtype=np.float64), np.asarray(lengths, dtype=np.float64)
    order = np.argsort(b)
    b, n = b[order], n[order]
    ok = np.isfinite(n[:-1]) & np.isfinite(n[1:]) & (n[1:] > 0)
    if not ok.any():
        return math.nan, math.nan, math.nan
    ratio = np.where(ok, n[:-1] / np.where(ok, n[1:], 1.0), -np.inf)
    i = int(np.argmax(ratio))
    return float(b[i]), float(b[i + 1]), float(ratio[i])


@dataclass(frozen=True)
class LengthFall:
    """How one exact theory curve's expected length falls with β, read against the heuristic's β."""

    n_betas: int
    ends_at: int
    """Grid βs at which the soft-optimal policy ends with probability 1 (a finite expected length)."""
    first: float
    last: float
    lo: float
    hi: float
    factor: float
    """The steepest fall: from β = lo to hi the expected length divides by ``factor``."""
    below_heuristic: float | None
    """The expected length at the largest grid β below the heuristic's threshold (None: no such β)."""


def length_fall(rows: dict[str, np.ndarray], heuristic_beta: float) -> LengthFall:
    """The numbers the theory page states about one curve of ``theory_curve``."""
    length = np.asarray(rows["expected_length"], dtype=np.float64)
    betas = np.asarray(rows["beta"], dtype=np.float64)
    lo, hi, factor = steepest_fall(betas, length)
    below = betas < heuristic_beta
    return LengthFall(
        n_betas=len(length),
        ends_at=int(np.isfinite(length).sum()),
        first=float(length[0]),
        last=float(length[-1]),
        lo=lo,
        hi=hi,
        factor=factor,
        below_heuristic=float(length[below][-1]) if below.any() else None,
    )


def first_beta_within(
    betas: Sequence[float], lengths: Sequence[float], level: float, factor: float = 2.0
) -> float | None:
    """The smallest grid β whose expected length is at most ``factor`` × ``level`` (e.g. twice the
    shortest path); None if none is."""
    b, n = np.asarray(betas, dtype=np.float64), np.asarray(lengths, dtype=np.float64)
    close = np.isfinite(n) & (n <= factor * level)
    return float(b[close].min()) if close.any() else None


def hard_level(env: str | TabularMDP, gamma: float = 0.95) -> Evaluation:
    """The exact hard (value-iteration) policy's expected return, length and entropy."""
    mdp = compile_env(env) if isinstance(env, str) else env
    return evaluate(mdp, solve(mdp, "hard", gamma=gamma).pi)


@dataclass(frozen=True)
class StepBalance:
    """One step of the soft objective β·r + H(π): the entropy bonus against the step cost."""

    n_actions: int
    entropy_bonus: float
    """log|A| (nats): the most entropy a policy can collect per step (uniform over actions)."""
    step_reward: float
    """The env's commonest reward of a step that does not end the episode (CliffWalking: -1)."""
    threshold_beta: float
    """β below which a uniform step pays: log|A| / |step_reward| (inf without a step cost). The
    heuristic's threshold, not the exact policy's: its expected length has no jump there."""

    def net(self, beta: float) -> float:
        """Soft reward of one uniformly random step at β: β·step_reward + log|A|."""
        return beta * self.step_reward + self.entropy_bonus


def step_balance(mdp: TabularMDP) -> StepBalance:
    """The heuristic for why small β wanders: while β·|step cost| < log|A|, every step of a
    uniform walk pays."""
    live = (mdp.prob > 0) & ~mdp.terminated & ~mdp.terminal[:, None, None]
    values, counts = np.unique(mdp.reward[live], return_counts=True)
    step_reward = float(values[np.argmax(counts)]) if values.size else 0.0
    bonus = math.log(mdp.n_actions)
    threshold = bonus / -step_reward if step_reward < 0 else math.inf
    return StepBalance(mdp.n_actions, bonus, step_reward, threshold)


def train_final(
    config: TrainConfig, tail: int, cancel: np.ndarray | None = None
) -> tuple[dict[str, np.ndarray], np.ndarray, int]:
    """Train ``config`` chunk by chunk keeping only each seed's last ``tail`` episodes:
    ``(final, truncated, capped)`` as :func:`_final` gives for the whole history (the same
    numbers), in memory that grows with seeds x tail only. SweepCancelled once ``cancel[0]`` is set."""
    mdp = build_mdp(config)
    hyper = hyper_of(config, mdp)
    state = AgentState.fresh(mdp, config.seed_list)
    window: dict[str, np.ndarray] = {}
    capped = 0
    while state.episode < config.episodes:
        _check_cancel(cancel)
        chunk = train_blocks(mdp, state, hyper, min(CHUNK_EPISODES, config.episodes - state.episode), cancel)
        if chunk is None:
            raise SweepCancelled("the sweep was cancelled")
        capped += int(chunk.truncated.sum())
        for name in SEED_FIELDS:
            new = getattr(chunk, name)
            window[name] = (np.concatenate([window[name], new], axis=1) if name in window else new)[:, -int(tail) :]
    final, truncated, _ = _final(window, tail)
    return final, truncated, capped


def _columns(history: History) -> dict[str, np.ndarray]:
    """A history's filled per-seed columns by name."""
    return {f: getattr(history, f)[:, : history.n] for f in SEED_FIELDS}


def _final(columns: dict[str, np.ndarray], tail: int) -> tuple[dict[str, np.ndarray], np.ndarray, int]:
    """Each seed's mean of every metric over its last ``tail`` episodes, its truncated share,
    and how many of the columns' episodes were cut (all seeds)."""
    n = columns["truncated"].shape[1]
    cols = slice(max(0, n - int(tail)), n)
    final = {m: columns[_HISTORY_FIELD[m]][:, cols].astype(np.float64).mean(axis=1) for m in METRICS}
    return final, columns["truncated"][:, cols].mean(axis=1), int(columns["truncated"].sum())


def _check_cancel(cancel: np.ndarray | None) -> None:
    if cancel is not None and cancel[0]:
        raise SweepCancelled("the sweep was cancelled")


def _exact(mdp: TabularMDP, method: str, beta: float, gamma: float, as_printed: bool = False) -> dict[str, float]:
    """Expected return, length and visit-weighted entropy of an exact policy; NaN where it never ends."""
    try:
        ev = evaluate(mdp, solve(mdp, method, beta=beta, gamma=gamma, as_printed=as_printed).pi)
    except SolverError:
        ev = None
    if ev is None or ev.expected_length is None:
        return {m: math.nan for m in METRICS}
    return {"return": ev.expected_return, "length": ev.expected_length, "entropy": ev.mean_entropy}


def _first_from_which_on(betas: np.ndarray, ok: np.ndarray) -> float | None:
    """The smallest β such that ``ok`` holds at it and at every larger β of the grid."""
    order = np.argsort(betas)
    best = None
    for i in order[::-1]:
        if not ok[i]:
            break
        best = float(betas[i])
    return best
