"""The deep commands' parameters, one spec each (:mod:`rlinf.core.params`), as TrainConfig's are
for the tabular ones: ``rlinf deep train|goals|finetune`` read their flags, ``--help`` text,
ranges and validation from these fields, and the studies run on the same dataclasses
(``goals.Settings`` is :class:`GoalsSettings`, ``finetune.Settings`` :class:`FinetuneSettings`).

No JAX here: ``rlinf --help`` and a rejected flag need none.
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import Any

from rlinf.core.errors import BadValue
from rlinf.core.params import Range, param, params_of

ALGOS = ("dqn", "soft-dqn", "sac", "td3")
ENVS = ("rlinf/MultiGoalContinuous-v0", "rlinf/MultiGoalDiscrete-v0", "CliffWalking-v1")
"""The worlds ``train`` runs on: the continuous one for SAC/TD3, the other two for (soft) DQN."""
DEFAULT_BETA = 0.1
"""β of soft DQN and SAC on the multi-goal world: a step there costs tens (30·|a|² + d²), so at
β = 0.1 a difference of 10 in reward is worth a factor e in probability."""
MAX_SEEDS = 256
MAX_STEPS = 5_000_000
"""Env steps per seed one call may ask for (logs are kept per step: 5M steps of 16 seeds is about 1.5 GB)."""
MAX_SEED = 2**32 - 1
"""Seeds are uint32 PRNG keys."""


def _seeds(default: int, doc: str) -> Any:
    return param(default, label="Seeds", doc=doc, range=Range(1, MAX_SEEDS, whole=True))


def _first_seed() -> Any:
    return param(0, label="First seed", doc="first seed S", range=Range(0, MAX_SEED, whole=True))


def _blocks() -> Any:
    return param(
        2,
        label="Blocks",
        doc="disjoint seed blocks; robust only when every block agrees",
        range=Range(1, 8, whole=True),
    )


def _steps(default: int, doc: str, flag: str = "") -> Any:
    return param(default, label="Steps", doc=doc, range=Range(1, MAX_STEPS, whole=True), flag=flag)


def _beta(default: float | None) -> Any:
    return param(
        default, label="β", doc="β of the soft learners: reward scale = 1/temperature", range=Range(0, open_low=True)
    )


def _actuation() -> Any:
    return param(30.0, label="Actuation cost", doc="multi-goal: −c·|a|² per step", range=Range(0))


def _distance_power() -> Any:
    return param(2, label="Distance power", doc="multi-goal: distance cost d² (2) or d (1)", choices=(1, 2))


@dataclass(frozen=True)
class TrainSettings:
    """``rlinf deep train``: one learner over one seed block."""

    algo: str = param("sac", label="Algorithm", doc="the learner", choices=ALGOS)
    env: str | None = param(
        None, label="Env", doc="the world (default: the multi-goal world of the algo's actions)", choices=ENVS
    )
    features: str = param("onehot", label="Features", doc="CliffWalking's features", choices=("onehot", "rowcol"))
    max_steps: int = param(100, label="Step cap", doc="CliffWalking's step cap", range=Range(1, 100_000, whole=True))
    seeds: int = _seeds(4, "seeds, trained in vmapped blocks of up to 8 (one compiled program each)")
    first_seed: int = _first_seed()
    steps: int = _steps(16_000, "env steps per seed")
    beta: float | None = _beta(None)
    gamma: float | None = param(None, label="γ", doc="discount", range=Range(0, 1, open_high=True))
    autotune: bool = param(False, label="Autotune", doc="SAC: tune the temperature to entropy −dim(A)")
    actuation_cost: float = _actuation()
    distance_power: int = _distance_power()


@dataclass(frozen=True)
class GoalsSettings:
    """``rlinf deep goals``: Fig. 4.1 deep."""

    seeds: int = _seeds(8, "K, seeds per block (a sign test over 8 units needs all 8 to call a difference)")
    blocks: int = _blocks()
    first_seed: int = _first_seed()
    steps: int = _steps(16_000, "env steps per seed")
    rollouts: int = param(64, label="Rollouts", doc="evaluation episodes per seed", range=Range(1, 4096, whole=True))
    beta: float = _beta(DEFAULT_BETA)
    actuation_cost: float = _actuation()
    distance_power: int = _distance_power()


@dataclass(frozen=True)
class FinetuneSettings:
    """``rlinf deep finetune``: Fig. 4.2 deep, small."""

    seeds: int = _seeds(8, "K, seeds per block")
    blocks: int = _blocks()
    first_seed: int = _first_seed()
    pretrain_steps: int = _steps(16_000, "env steps per seed of pretraining (all four goals paying)", flag="steps")
    finetune_steps: int = _steps(8_000, "env steps per seed of fine-tuning (only east pays)")
    beta: float = _beta(DEFAULT_BETA)
    fine_tuners: tuple[str, ...] = ("dqn", "soft-dqn")
    """Each learner here fine-tunes every arm (soft DQN at ``beta``); each gets its own verdict."""
    epsilon: float = 0.1
    """The fine-tuning learner's constant ε (the same for every arm)."""
    eval_every: int = 25
    """Vector steps between evaluations."""
    rollouts: int = 32
    threshold: float = 0.8
    """Share of evaluation rollouts that must end at the paying goal."""
    hold: int = 2
    """Consecutive evaluations at or above the threshold."""


def flag_of(name: str, cls: type) -> str:
    """The ``--flag`` a field is set by (its spec's ``flag``, else its name with dashes)."""
    return "--" + (params_of(cls)[name].flag or name).replace("_", "-")


def validate(settings: Any) -> Any:
    """BadValue (one line naming the flag and its range) unless every field with a spec holds;
    None is a field's "the learner's default". Returns ``settings``."""
    cls = type(settings)
    for name, spec in params_of(cls).items():
        value = getattr(settings, name)
        if value is None or isinstance(value, bool):
            continue
        if spec.choices and value not in spec.choices:
            shown = ", ".join(str(c) for c in spec.choices)
            raise BadValue(f"{flag_of(name, cls)} must be one of {shown}, got {value!r}")
        if spec.range is not None:
            spec.range.check(value, flag_of(name, cls), BadValue)
    blocks = getattr(settings, "blocks", 1)
    if settings.first_seed + settings.seeds * blocks - 1 > MAX_SEED:
        raise BadValue(f"--first-seed + seeds x blocks - 1 (the last seed) must be at most {MAX_SEED:,}")
    return settings


def from_args(cls: type, args: Any, **extra: Any) -> Any:
    """The ``cls`` the parsed flags describe (every field that has a flag), with ``extra`` set."""
    given = {f.name: getattr(args, f.name) for f in fields(cls) if f.name in params_of(cls) and hasattr(args, f.name)}
    return cls(**given, **extra)
