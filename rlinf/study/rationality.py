"""How rational was that? Two one-parameter models of a player's actions, fitted by maximum
likelihood to demonstrations and compared by log-likelihood per step.

Soft (Boltzmann) rationality: π_β(a|s) = exp(Q*_β(s,a) − V*_β(s)), the soft-optimal policy of
the world's TRUE reward at reward scale β, from exact soft value iteration
(:func:`rlinf.core.exact.solve`, method "soft": V(terminal) = 0, discount γ). The profile
log-likelihood ℓ(β) = Σ_steps log π_β(a|s) is computed exactly on a grid of
:data:`LOG_BETA_STEP` in log β over the project's β range and interpolated by cubic polynomials
in between; β̂ maximises it, and the 95% interval is every β with 2·(ℓ(β̂) − ℓ(β)) ≤ 3.841
(the likelihood-ratio interval; an end that reaches the range is reported as the range's end
and flagged).

ε-greedy: π_ε(a|s) = (1 − ε)·g(a|s) + ε/|A| around the hard-optimal policy g of value
iteration at the same γ. Ties in g (actions whose Q* is within :data:`TIE_TOLERANCE` of the
best, relatively): "split" spreads the greedy mass evenly over them, "first" gives it all to the
first (``np.argmax``, the study's code). ε̂ maximises the (concave) likelihood exactly.

Both models have one parameter, so their maximised log-likelihoods compare directly. The
verdict is tested at the level of episodes, held out: each half of the episodes (in play order)
is scored by both models fitted on the other half, and the per-episode differences get the
project's replicated sign test (:mod:`rlinf.study.replication`), one block per half.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from rlinf.core.config import BETA_MAX, BETA_MIN
from rlinf.core.demos import Demos
from rlinf.core.errors import BadValue
from rlinf.core.exact import solve
from rlinf.core.mdp import TabularMDP, compile_env
from rlinf.core.policy import logsumexp
from rlinf.study.replication import MIN_UNITS, Verdict, replicated

LOG_BETA_STEP = 0.05
"""Largest grid step in log β of the exact profile (324 soft solves over [0.001, 10000])."""
UPSAMPLE = 10
"""Interpolated points per grid step (a resolution of 0.5% in β)."""
FLAT_TOLERANCE = 1e-6
"""Log-likelihoods within this many nats of the maximum fit equally: the profile's numerical noise
(soft solves to 1e-12, interpolation) is far below it, any real preference of the data far above."""
CHI2_95 = 3.841458820694124
"""The 95% quantile of χ² with one degree of freedom."""
TIE_TOLERANCE = 1e-9
"""Hard Q-values within this fraction of max(1, |max Q|) of the best count as tied."""
TIE_RULES = ("split", "first")


@dataclass(frozen=True)
class BetaProfile:
    """log π_β for every β of the grid: the same for every demonstration set of one world and γ."""

    env_id: str
    gamma: float
    log_beta: np.ndarray
    """float[G]."""
    log_pi: np.ndarray
    """float[G, S, A]."""

    def grid_loglik(self, counts: np.ndarray) -> np.ndarray:
        """float[..., G]: ℓ at each grid β of the counts int[..., S, A]."""
        return np.tensordot(counts, self.log_pi, axes=([-2, -1], [1, 2]))

    def loglik(self, counts: np.ndarray, beta: float) -> float:
        """ℓ(β) of int[S, A] counts solved exactly at this β (no interpolation)."""
        return float(np.sum(counts * log_soft_policy(self.env_id, beta, self.gamma)))


def log_soft_policy(env_id: str, beta: float, gamma: float) -> np.ndarray:
    """float[S, A]: log π_β of the world's true reward (0 where the state is terminal)."""
    q = solve(compile_env(env_id), "soft", beta=beta, gamma=gamma).q
    return q - logsumexp(q)[:, None]


@functools.lru_cache(maxsize=8)
def beta_profile(env_id: str, gamma: float) -> BetaProfile:
    """The exact grid for one world and γ, computed once per process (about 3 s on the cliff)."""
    span = math.log(BETA_MAX) - math.log(BETA_MIN)
    log_beta = np.linspace(math.log(BETA_MIN), math.log(BETA_MAX), math.ceil(span / LOG_BETA_STEP) + 1)
    log_pi = np.stack([log_soft_policy(env_id, float(math.exp(b)), gamma) for b in log_beta])
    log_beta.flags.writeable = log_pi.flags.writeable = False
    return BetaProfile(env_id, float(gamma), log_beta, log_pi)


@dataclass(frozen=True)
class BetaFit:
    """β̂ and its 95% likelihood-ratio interval for one set of counts."""

    beta: float
    beta_low: float
    beta_high: float
    loglik: float
    n_steps: int
    low_open: bool
    """The interval reaches the smallest β of the range (the data cannot bound it from below)."""
    high_open: bool
    """The interval reaches the largest β (e.g. play that never strays from the best path)."""
    log_beta: np.ndarray
    """float[F]: the interpolated profile's x, for the figure."""
    profile: np.ndarray
    """float[F]: ℓ(β) there."""
    flat_low: float = math.nan
    """Smallest β around β̂ whose ℓ is within FLAT_TOLERANCE of the maximum (the flat top's start)."""
    flat_high: float = math.nan
    """Largest such β: every β in [flat_low, flat_high] fits equally; the data cannot choose among them."""

    @property
    def flat(self) -> bool:
        """The maximum is a plateau wider than the profile's resolution, not a point."""
        return self.flat_high > self.flat_low * math.exp(2 * LOG_BETA_STEP / UPSAMPLE)

    def flat_words(self) -> str:
        """ "any β in [a, b] fits equally" when the top is flat; "" when β̂ is a point."""
        if not self.flat:
            return ""
        return f"any β in [{self.flat_low:.3g}, {self.flat_high:.3g}] fits equally (ℓ within {FLAT_TOLERANCE:g} nats)"

    @property
    def loglik_per_step(self) -> float:
        return self.loglik / self.n_steps


def fit_beta(profile: BetaProfile, counts: np.ndarray) -> BetaFit:
    """Maximum likelihood β with its interval, for int[S, A] counts (see :func:`fit_betas`)."""
    return fit_betas(profile, counts[None])[0]


def fit_betas(profile: BetaProfile, counts: np.ndarray) -> list[BetaFit]:
    """:func:`fit_beta` of each of int[M, S, A] counts at once (one tensor product, then
    the interpolated profiles)."""
    x, curves = _upsampled(profile.log_beta, profile.grid_loglik(counts))
    # the argmax itself; a flat top around it is reported as the interval of β that fit equally
    top = curves.max(axis=1)
    best = np.argmax(curves, axis=1)
    flat = curves >= (top - FLAT_TOLERANCE)[:, None]
    inside = curves >= (top - CHI2_95 / 2)[:, None]
    idx = np.arange(x.size)
    left = np.where(~inside & (idx < best[:, None]), idx, -1).max(axis=1)
    right = np.where(~inside & (idx > best[:, None]), idx, x.size).min(axis=1)
    fits = []
    for m in range(len(curves)):
        a, b = _run_around(flat[m], int(best[m]))
        level = top[m] - CHI2_95 / 2
        low = x[0] if left[m] < 0 else _crossing(x, curves[m], left[m], left[m] + 1, level)
        high = x[-1] if right[m] >= x.size else _crossing(x, curves[m], right[m] - 1, right[m], level)
        fits.append(
            BetaFit(
                beta=float(math.exp(x[best[m]])),
                beta_low=float(math.exp(low)),
                beta_high=float(math.exp(high)),
                loglik=float(top[m]),
                n_steps=int(counts[m].sum()),
                low_open=bool(left[m] < 0),
                high_open=bool(right[m] >= x.size),
                log_beta=x,
                profile=curves[m],
                flat_low=float(math.exp(x[a])),
                flat_high=float(math.exp(x[b])),
            )
        )
    return fits


def _run_around(mask: np.ndarray, i: int) -> tuple[int, int]:
    """(first, last) index of the run of True in ``mask`` that contains ``i``."""
    off = np.flatnonzero(~mask)
    before, after = off[off < i], off[off > i]
    return (int(before[-1]) + 1 if before.size else 0), (int(after[0]) - 1 if after.size else mask.size - 1)


def _crossing(x: np.ndarray, y: np.ndarray, i: int, j: int, level: float) -> float:
    """Where the segment from point i to point j of the fine profile crosses ``level``."""
    if y[j] == y[i]:
        return float(x[i])
    return float(x[i] + (level - y[i]) * (x[j] - x[i]) / (y[j] - y[i]))


def _upsampled(x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Cubic (four-point Lagrange) interpolation of y[M, G] at UPSAMPLE points per step; the
    two end steps are linear."""
    u = np.arange(UPSAMPLE) / UPSAMPLE
    # [4, U]: the weights of nodes i-1, i, i+1, i+2 for the points i + u
    weights = np.stack(
        [
            -u * (u - 1) * (u - 2) / 6,
            (u + 1) * (u - 1) * (u - 2) / 2,
            -(u + 1) * u * (u - 2) / 2,
            (u + 1) * u * (u - 1) / 6,
        ]
    )
    g = x.size
    inner = np.stack([y[:, j : j + g - 3] for j in range(4)], axis=1)  # [M, 4, G-3]: intervals 1..G-3
    mid = np.einsum("mkn,ku->mnu", inner, weights).reshape(len(y), -1)
    first = y[:, :1] + np.outer(y[:, 1] - y[:, 0], u).reshape(len(y), -1)
    last = y[:, -2:-1] + np.outer(y[:, -1] - y[:, -2], u).reshape(len(y), -1)
    curves = np.concatenate([first, mid, last, y[:, -1:]], axis=1)
    xs = np.concatenate([x[:-1, None] + u[None] * (x[1:] - x[:-1])[:, None]]).ravel()
    return np.append(xs, x[-1]), curves


# ---------------------------------------------------------------------------- ε-greedy


@functools.lru_cache(maxsize=8)
def greedy_policy(env_id: str, gamma: float, ties: str) -> np.ndarray:
    """float[S, A]: the hard-optimal policy of value iteration, ties by ``ties`` (read-only)."""
    if ties not in TIE_RULES:
        raise BadValue(f"unknown tie rule {ties!r}: choose one of {', '.join(TIE_RULES)}")
    q = solve(compile_env(env_id), "hard", gamma=gamma).q
    top = q.max(axis=1, keepdims=True)
    best = q >= top - TIE_TOLERANCE * np.maximum(1.0, np.abs(top))
    g = best / best.sum(axis=1, keepdims=True) if ties == "split" else np.eye(q.shape[1])[np.argmax(q, axis=1)]
    g.flags.writeable = False
    return g


@dataclass(frozen=True)
class EpsFit:
    eps: float
    loglik: float
    n_steps: int
    ties: str

    @property
    def loglik_per_step(self) -> float:
        return self.loglik / self.n_steps


def eps_loglik(greedy: np.ndarray, counts: np.ndarray, eps: float | np.ndarray) -> np.ndarray:
    """ℓ(ε) = Σ N(s,a)·log((1 − ε)·g(a|s) + ε/|A|) of counts int[..., S, A] (−inf if a
    played action has probability 0)."""
    eps = np.asarray(eps, dtype=np.float64)[..., None, None]
    with np.errstate(divide="ignore"):
        logp = np.log((1 - eps) * greedy + eps / greedy.shape[1])
    return np.sum(counts * np.where(counts > 0, logp, 0.0), axis=(-2, -1))


def fit_eps(greedy: np.ndarray, counts: np.ndarray, ties: str) -> EpsFit:
    """ε̂ by bisection on the derivative of the concave ℓ(ε) over [0, 1]."""
    n = counts[counts > 0].astype(np.float64)
    g = greedy[counts > 0]
    a = greedy.shape[1]

    def slope(eps: float) -> float:
        return float(np.sum(n * (1 / a - g) / ((1 - eps) * g + eps / a)))

    if not n.size:
        raise BadValue("no steps to fit")
    if np.all(g > 0) and slope(0.0) <= 0:
        eps = 0.0
    elif slope(1.0) >= 0:
        eps = 1.0
    else:
        lo, hi = 0.0, 1.0
        for _ in range(100):
            mid = (lo + hi) / 2
            lo, hi = (mid, hi) if slope(mid) > 0 else (lo, mid)
        eps = (lo + hi) / 2
    return EpsFit(float(eps), float(eps_loglik(greedy, counts, eps)), int(counts.sum()), ties)


# ---------------------------------------------------------------------------- the comparison


@dataclass(frozen=True)
class Comparison:
    """Both models fitted to one demonstration set, and which explains it better."""

    env_id: str
    gamma: float
    n_steps: int
    n_episodes: int
    n_actions: int
    """Uniform play has −log n_actions nats per step."""
    soft: BetaFit
    eps: dict[str, EpsFit]
    """ε-greedy under each tie rule."""
    replication: Verdict
    """Per-episode ℓ(soft) − ℓ(ε-greedy, ties split) of each half of the episodes, both models
    fitted on the other half, sign-tested half by half (rlinf.study.replication)."""
    held_out_per_step: float = math.nan
    """Σ of those held-out differences over every episode, per step: this player's one number when
    players are the units (rlinf.study.class_view); NaN with fewer than two episodes."""

    def winner(self) -> str:
        """ "soft", "eps-greedy", or the replication's word when it names no model."""
        word = self.replication.word
        return word.removeprefix("robust-") if word.startswith("robust-") else word

    def verdict(self) -> str:
        """The numbers in a sentence, and what they say about the study's claim."""
        return " ".join(self.verdict_lines())

    def verdict_lines(self) -> list[str]:
        """:meth:`verdict` as short paragraphs: the fits, the held-out test, the claim."""
        s, e, first = self.soft, self.eps["split"], self.eps["first"]
        lines = [
            f"On {self.n_steps} steps in {self.n_episodes} episodes (γ = {self.gamma:g}): soft-optimal with "
            f"β̂ = {s.beta:.3g} (95% interval {s.beta_low:.3g} to {s.beta_high:.3g}"
            f"{', open at the range end' if s.low_open or s.high_open else ''}"
            f"{'; ' + s.flat_words() if s.flat else ''}) gives {s.loglik_per_step:.4f} "
            f"nats per step; ε-greedy with ε̂ = {e.eps:.3g} (ties split) gives {e.loglik_per_step:.4f} "
            f"({first.loglik_per_step:.4f} with ε̂ = {first.eps:.3g} when ties go to the first action).",
            f"Uniform play would give {-math.log(self.n_actions):.4f}. Soft minus ε-greedy: "
            f"{s.loglik_per_step - e.loglik_per_step:+.4f} nats per step.",
        ]
        blocks = [
            f"soft ahead in {b.wins}, behind in {b.losses} of {len(b.seeds)} (sign test p = {b.p:.3g})"
            for b in self.replication.blocks
        ]
        if blocks:
            lines.append(
                "Held out (each half of the episodes scored by both models fitted on the other half): "
                + "; ".join(blocks)
                + "."
            )
        return [*lines, _CLAIM[self.replication.word]]

    def headline(self) -> str:
        """One plain sentence: which model explains this play, and how rational it looks."""
        s = self.soft
        fit = f"β̂ = {s.beta:.3g}, 95% interval {s.beta_low:.3g} to {s.beta_high:.3g}"
        fit += f"; {s.flat_words()}" if s.flat else ""
        said = {
            "robust-soft": "The soft-optimal model explains this play better than ε-greedy, in both halves",
            "robust-eps-greedy": "ε-greedy explains this play better than the soft-optimal model, in both halves",
            "leans-soft": "This play leans towards the soft-optimal model, not significantly in both halves",
            "leans-eps-greedy": "This play leans towards ε-greedy, not significantly in both halves",
            "no-difference": "Neither model explains this play better",
            "not-detected": "No difference found between the models (too few episodes to be sure)",
            "inconclusive": "The two halves of the play disagree about which model explains it",
            "too-few": "Too few episodes to tell which model explains this play",
        }[self.replication.word]
        return f"{said} ({fit})."


CONVENTIONS_TEXT = (
    "Conventions: V(goal) = 0 and discount γ in both models (so at small β the soft-optimal policy is not "
    "uniform: it avoids the goal, which ends its entropy); the hard policy is value iteration's at the same γ.",
    "'Ties split' spreads ε-greedy's greedy mass evenly over actions within 1e-9 of the best Q, 'ties first' gives "
    "it to the first such action (np.argmax, the study's code); the ε mass is uniform over all four actions. The "
    "95% interval is the likelihood-ratio one (χ²₁); β̂ is the profile's argmax.",
    "The verdict is held out and replicated: each half of the episodes is scored by both models fitted on the "
    "other half, and a model is called better only if a sign test over that half's episodes is significant at 5% "
    "in both halves the same way.",
    "The study's claim ('good model for human behavior') is about people in general: one player's set can support "
    "or fail it for that player only; the class page pools players.",
)
"""How the fit is measured, one short paragraph each (the Play page's method)."""

_CLAIM = {
    "robust-soft": "The soft model explains the play better in both halves: this play supports the study's claim.",
    "robust-eps-greedy": (
        "ε-greedy explains the play better in both halves: this play does not support the study's claim that "
        "soft optimality is the better model of human behaviour."
    ),
    "no-difference": (
        "Neither model is better in either half: this play does not support the claim that soft optimality "
        "models it better than ε-greedy."
    ),
    "inconclusive": "Inconclusive: the halves disagree, so this play neither supports nor refutes the study's claim.",
    "leans-soft": (
        "Both halves lean towards the soft model but not both significantly: a hint for the study's claim, not "
        "a replicated result."
    ),
    "leans-eps-greedy": (
        "Both halves lean towards ε-greedy but not both significantly: a hint against the study's claim, not a "
        "replicated result."
    ),
    "not-detected": (
        "Neither model is better in either half, but with so few episodes a real difference could go unseen "
        "(power below 80%): no evidence either way on the study's claim."
    ),
    "too-few": (
        f"Too few episodes to tell (each half needs {MIN_UNITS} episodes the models score differently): "
        "inconclusive, no verdict on the study's claim."
    ),
}


def compare(mdp: TabularMDP, demos: Demos, gamma: float = 0.95) -> Comparison:
    """Fit both models to ``demos`` (checked against ``mdp`` already) and compare them."""
    profile = beta_profile(mdp.env_id, float(gamma))
    greedy = {rule: greedy_policy(mdp.env_id, float(gamma), rule) for rule in TIE_RULES}
    counts = demos.counts(mdp.n_states, mdp.n_actions)
    per_episode = demos.episode_counts(mdp.n_states, mdp.n_actions)
    half = len(per_episode) // 2
    parts = [np.arange(half), np.arange(half, len(per_episode))] if half else []
    blocks = [
        (part.tolist(), _held_out(profile, greedy["split"], per_episode[other], per_episode[part]))
        for part, other in zip(parts, parts[::-1])
    ]
    return Comparison(
        env_id=mdp.env_id,
        gamma=float(gamma),
        n_steps=int(counts.sum()),
        n_episodes=len(per_episode),
        n_actions=mdp.n_actions,
        soft=fit_beta(profile, counts),
        eps={rule: fit_eps(greedy[rule], counts, rule) for rule in TIE_RULES},
        replication=replicated(blocks, "soft", "eps-greedy"),
        held_out_per_step=float(sum(d.sum() for _, d in blocks) / counts.sum()) if blocks else math.nan,
    )


def _held_out(profile: BetaProfile, greedy: np.ndarray, fit_on: np.ndarray, score: np.ndarray) -> np.ndarray:
    """float[E]: ℓ(soft) − ℓ(ε-greedy) of each episode of ``score``, both fitted on ``fit_on``."""
    counts = fit_on.sum(axis=0)
    log_pi = log_soft_policy(profile.env_id, fit_beta(profile, counts).beta, profile.gamma)
    eps = fit_eps(greedy, counts, "split").eps
    return np.sum(score * log_pi, axis=(1, 2)) - eps_loglik(greedy, score, np.full(len(score), eps))
