"""The robustness experiment's settings and public constants: agents, seeds, perturbations, columns.

Kept apart from the evaluation (rlinf.study.robustness.evaluate) and the verdicts
(rlinf.study.robustness.verdict) so that a page or the CLI can validate settings and name the CSV's
columns without importing the trainers.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from rlinf.core.config import MAX_SEEDS, ConfigError, TrainConfig, check_beta
from rlinf.core.coverage import COVERAGE_COLUMNS
from rlinf.core.perturb import KINDS
from rlinf.core.policy import TIE_RULES

DEFAULT_BETAS = (1.0, 3.0, 10.0)
DEFAULT_PS = tuple(round(0.05 * i, 2) for i in range(11))
"""p = 0, 0.05, …, 0.5."""
ROBUST_ENVS = ("CliffWalking-v1", "CliffWalkingSlippery-v1", "FrozenLake-v1", "FrozenLake8x8-v1")
"""Registered grid worlds with four compass moves and hazards: the worlds a perturbation is defined on."""
MAX_BETAS = 6
MAX_PS = 21
CHAIN_BATCH = 256
"""Policies evaluated together: 256 × 64² floats is 8 MB per matrix stack on FrozenLake8x8."""
MAX_P = 0.6
"""Strongest perturbation: past it a wind leaves so little way to the goal that the undiscounted
optimum (tens of thousands of steps) is beyond value iteration's reach."""
CONVENTIONS = ("discounted", "capped")
"""Which return a verdict compares: E[Σ γᵗ r], or the undiscounted return cut at the step cap."""
MEASURES = (
    "expected_return",
    "optimum",
    "regret",
    "capped_return",
    "capped_optimum",
    "capped_regret",
    "p_cut",
    "optimum_p_cut",
    *COVERAGE_COLUMNS,
    "p_goal",
)
"""The numbers measured per (agent, seed, kind, p)."""
REACHES_GOAL = 0.99
"""A policy "reaches the goal" when its episode, from the unperturbed world's start, ends in the goal
within the step cap with at least this probability: a policy that loops for ever is not robust."""
OPTIMUM_OF = {"expected_return": "optimum", "capped_return": "capped_optimum"}
"""The optimum that bounds each return."""
ROBUST_COLUMNS = (
    "env",
    "agent",
    "algo",
    "beta",
    "ties",
    "seed",
    "kind",
    "p",
    "gamma",
    "cap",
    *MEASURES,
    "policy_id",
)


@dataclass(frozen=True)
class Agent:
    """One trained learner read one way: its algorithm, β (soft) and tie rule (hard)."""

    algo: str
    beta: float | None = None
    ties: str | None = None

    @property
    def name(self) -> str:
        return f"soft-b{self.beta:g}" if self.algo == "soft" else f"{self.algo}-{self.ties}"


@dataclass(frozen=True)
class RobustConfig:
    """The experiment: agents, seeds (``seeds`` per block × ``replicates`` blocks), perturbations."""

    env: str = "CliffWalking-v1"
    betas: tuple[float, ...] = DEFAULT_BETAS
    seeds: int = 10
    """Seeds per block; blocks are disjoint: seed…seed+K−1, seed+K…, …"""
    replicates: int = 2
    seed: int = 0
    kinds: tuple[str, ...] = KINDS
    ps: tuple[float, ...] = DEFAULT_PS
    train: TrainConfig = field(default_factory=TrainConfig)
    """Everything else of training (the study's defaults); its env, algo, β and seeds are set here."""

    def validate(self) -> RobustConfig:
        """Raise ConfigError (one line) naming the first bad setting; return self. The env must be
        one of ROBUST_ENVS (checked before anything is made)."""
        if self.env not in ROBUST_ENVS:
            raise ConfigError(f"robustness runs on the grid worlds {', '.join(ROBUST_ENVS)}; not on {self.env!r}")
        if not 1 <= len(self.betas) <= MAX_BETAS:
            raise ConfigError(f"give 1..{MAX_BETAS} betas, got {len(self.betas)}")
        for beta in self.betas:
            check_beta(beta)
        if len(set(self.betas)) != len(self.betas):
            raise ConfigError("each beta once, please")
        if not (1 <= self.replicates and 1 <= self.seeds and self.seeds * self.replicates <= MAX_SEEDS):
            raise ConfigError(f"seeds x replicates must be in 1..{MAX_SEEDS:,}, got {self.seeds} x {self.replicates}")
        bad = [k for k in self.kinds if k not in KINDS]
        if bad or not self.kinds or len(set(self.kinds)) != len(self.kinds):
            raise ConfigError(f"kinds must be distinct names among {', '.join(KINDS)}, got {', '.join(self.kinds)}")
        if not 1 <= len(self.ps) <= MAX_PS or any(not 0.0 <= p <= MAX_P for p in self.ps):
            raise ConfigError(f"give 1..{MAX_PS} perturbation levels p in [0, {MAX_P:g}], got {self.ps}")
        if list(self.ps) != sorted(set(self.ps)):
            raise ConfigError("perturbation levels p must be increasing, each once")
        self.train_config("q").validate()
        if self.train.edits or self.train.as_printed:
            raise ConfigError(
                "robustness trains on the registered world with the textbook updates: no edits, not as printed"
            )
        if not 0.0 <= self.train.gamma < 1.0:
            raise ConfigError(f"the discounted evaluation needs gamma < 1, got {self.train.gamma}")
        return self

    @property
    def all_seeds(self) -> int:
        return self.seeds * self.replicates

    def train_config(self, algo: str, beta: float = 1.0) -> TrainConfig:
        return self.train.with_(env=self.env, algo=algo, beta=beta, seeds=self.all_seeds, seed=self.seed)

    @property
    def trainings(self) -> list[tuple[str, float | None]]:
        """(algo, β or None) of each training, in order: the units ``on_progress`` counts."""
        return [("q", None), ("sarsa", None)] + [("soft", b) for b in self.betas]

    @property
    def agents(self) -> list[Agent]:
        hard = [Agent(algo, ties=t) for algo in ("q", "sarsa") for t in TIE_RULES]
        return hard + [Agent("soft", beta=b) for b in self.betas]
