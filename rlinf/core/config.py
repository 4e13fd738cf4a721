"""Training configuration: one frozen dataclass, validated once, with a run id derived from it."""

from __future__ import annotations

import hashlib
import json
import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field, replace

from rlinf.core import settings
from rlinf.core.errors import UserError
from rlinf.core.params import Range, param, params_of

ALGOS = ("q", "sarsa", "expected_sarsa", "soft")
"""Algorithm names as the CLI and CSV spell them."""
SOFT_ALGOS = ("soft",)
"""Algorithms with a reward scale β (inverse temperature)."""
DEFAULT_MAX_STEPS = 10_000
"""Step cap for envs that register none (CliffWalking): a soft agent at β = 1 wanders for ever."""
AS_PRINTED_MAX_STEPS = 10_000_000
"""Safety cap of the as-printed mode (the study has none): far above any episode it reaches."""
AS_PRINTED_ALGOS = ("q", "soft")
"""The algorithms the study's appendix prints code for."""

MAX_EPISODES = 1_000_000
MAX_SEEDS = 1_000
MAX_SEED_EPISODES = settings.later(settings.whole, "RLINF_MAX_SEED_EPISODES", 20_000_000)
"""Bounds that keep a run's in-memory record (about 30 bytes per seed-episode) reasonable; the
run-size cap is set by RLINF_MAX_SEED_EPISODES (a server for many users may lower it)."""
MAX_SEED = 2**62
MAX_STEP_CAP = 10**9
"""Integers the kernels take as int64."""
BETA_MIN, BETA_MAX = 1e-3, 1e4
"""The reward scales every part of rlinf handles (training, tweaks, exact solvers, pictures)."""


class ConfigError(UserError, ValueError):
    """A configuration a user typed that cannot be trained; the message is one line."""


@dataclass(frozen=True)
class TrainConfig:
    """Everything that determines a run; the study's Fig. 3.4 experiment by default."""

    env: str = param("CliffWalking-v1", label="Environment", doc="gymnasium id of a tabular env with a P table")
    algo: str = param("q", label="Algorithm", doc="one of q, sarsa, expected_sarsa, soft")
    episodes: int = param(1000, label="Episodes", doc="episodes per seed", range=Range(1, MAX_EPISODES, whole=True))
    seeds: int = param(
        1, label="Seeds", doc="number of seeds: seed, seed+1, ..., seed+seeds-1", range=Range(1, MAX_SEEDS, whole=True)
    )
    seed: int = param(
        0, label="First seed", doc="first seed", range=Range(0, MAX_SEED, whole=True, shown=f"0..{MAX_SEED}")
    )
    alpha: float = param(
        0.8, label="α (step size)", symbol="α", doc="step size α", range=Range(0, 1, open_low=True), step=0.05
    )
    gamma: float = param(0.95, label="γ (discount)", symbol="γ", doc="discount γ", range=Range(0, 1), step=0.01)
    eps_start: float = param(
        0.9, label="ε start", symbol="ε start", doc="ε at episode 0", range=Range(0, 1), step=0.05, flag="eps-start"
    )
    eps_end: float = param(
        0.1, label="ε end", symbol="ε end", doc="floor of ε", range=Range(0, 1), step=0.05, flag="eps-end"
    )
    eps_decay: float = param(
        0.001,
        label="ε decay / episode",
        symbol="ε decay",
        doc="ε falls by this much per episode: ε_e = max(ε_start − e·decay, ε_end)",
        range=Range(0),
        step=0.001,
        flag="eps-decay",
    )
    beta: float = param(
        1.0,
        label="β (reward scale)",
        symbol="β",
        doc="reward scale β of soft Q-learning (inverse temperature); unused by the hard algorithms",
        range=Range(BETA_MIN, BETA_MAX),
    )
    max_steps: int | None = param(
        None,
        label="Step cap (0 = env default)",
        symbol="step cap",
        doc="step cap per episode; none means the env's registered limit, else 10,000",
        range=Range(1, MAX_STEP_CAP, whole=True),
        step=100.0,
        flag="max-steps",
    )
    edits: tuple = field(default=())
    """World edits (rlinf.core.envs.CellEdit) applied before training; empty for the env as registered."""
    as_printed: bool = param(
        False,
        label="As printed (the study's code)",
        doc="the appendix code's semantics: first-index argmax, no terminal masking, no step cap",
    )

    def validate(self) -> TrainConfig:
        """Raise ConfigError naming the first bad field (SettingError for an unusable RLINF_*
        variable); return self so calls chain."""
        settings.check()
        if self.algo not in ALGOS:
            raise ConfigError(f"unknown algo {self.algo!r}: choose one of {', '.join(ALGOS)}")
        for name, spec in PARAMS.items():
            value = getattr(self, name)
            if spec.range is None or (name == "max_steps" and value is None):
                continue
            if name == "beta":
                check_beta(value)
            else:
                spec.range.check(value, spec.flag or name, ConfigError)
        _check(
            self.seeds * self.episodes <= MAX_SEED_EPISODES,
            f"seeds x episodes must be at most {MAX_SEED_EPISODES:,} (the record is kept in memory), "
            f"got {self.seeds * self.episodes:,}",
        )
        _check(
            self.seed + self.seeds - 1 <= MAX_SEED,
            f"seed + seeds - 1 (the last seed) must be at most {MAX_SEED}, got {self.seed + self.seeds - 1}",
        )
        _check(
            not self.as_printed or self.algo in AS_PRINTED_ALGOS,
            f"as-printed exists for the study's algorithms {' and '.join(AS_PRINTED_ALGOS)} only, got {self.algo}",
        )
        return self

    @property
    def uses_beta(self) -> bool:
        return self.algo in SOFT_ALGOS

    @property
    def ties(self) -> str:
        """How the run reads greedy ties in its Q-table: "first" (np.argmax, the study's code) as
        printed, "split" evenly otherwise (what its Q CSV's pi, pictures and checks use)."""
        return "first" if self.as_printed else "split"

    @property
    def seed_list(self) -> list[int]:
        return list(range(self.seed, self.seed + self.seeds))

    def resolved_max_steps(self, env_limit: int | None) -> int:
        """The step cap in force: the user's, else the env's TimeLimit, else 10,000 (as printed:
        the safety cap, since the study's loop has none)."""
        return self.max_steps or env_limit or (AS_PRINTED_MAX_STEPS if self.as_printed else DEFAULT_MAX_STEPS)

    def to_dict(self) -> dict:
        """JSON-ready dict (edits as plain dicts)."""
        data = asdict(self)
        data["edits"] = [asdict(e) for e in self.edits]
        return data

    @classmethod
    def from_dict(cls, data: dict) -> TrainConfig:
        from rlinf.core.envs import CellEdit

        known = {k: v for k, v in data.items() if k in cls.__dataclass_fields__}
        known["edits"] = tuple(CellEdit(**e) for e in known.get("edits", ()))
        return cls(**known)

    def with_(self, **changes) -> TrainConfig:
        return replace(self, **changes)

    def default_run_id(self) -> str:
        """A readable id with a hash of the config: same command and seed, same id (and bytes).
        ``as_printed`` enters the hash only when set, so default ids predate it unchanged."""
        data = self.to_dict()
        if not self.as_printed:
            del data["as_printed"]
        digest = hashlib.sha1(json.dumps(data, sort_keys=True).encode()).hexdigest()
        env = self.env.replace("/", "-")
        beta = f"-b{self.beta:g}" if self.uses_beta else ""
        printed = "-printed" if self.as_printed else ""
        return f"{self.algo}{beta}{printed}-{env}-s{self.seed}x{self.seeds}-{digest[:8]}"


PARAMS = params_of(TrainConfig)
"""Each parameter's spec (label, symbol, help, range), declared once on TrainConfig's fields."""
RANGES = {name: spec.range.text for name, spec in PARAMS.items() if spec.range is not None} | {
    "seed_episodes": f"seeds × episodes at most {MAX_SEED_EPISODES:,} (RLINF_MAX_SEED_EPISODES)",
    "epsilon": PARAMS["eps_start"].range.text,
}
"""Each parameter's allowed values in words: the CLI, every page and the tweak panel show these
and :meth:`TrainConfig.validate` enforces the ranges they are written from."""


TWEAK_FIELDS = {"alpha": ("alpha",), "beta": ("beta",), "epsilon": ("eps_start", "eps_end")}
"""What a tweak of a running run sets, by name: an ε tweak fixes ε (the schedule stops there)."""


def tweak_fields(values: dict[str, float]) -> dict[str, float]:
    """The config (and hyper-parameter) fields a tweak ``{name: value}`` sets."""
    return {field: float(value) for name, value in values.items() for field in TWEAK_FIELDS[name]}


def check_beta(beta: float, name: str = "beta") -> float:
    """``beta`` if it is a finite number in [BETA_MIN, BETA_MAX], else ConfigError (one line)."""
    if isinstance(beta, bool) or not isinstance(beta, (int, float)) or not math.isfinite(beta):
        raise ConfigError(f"{name} must be a finite number in {RANGES['beta']}, got {beta}")
    _check(BETA_MIN <= beta <= BETA_MAX, f"{name} must be in {RANGES['beta']}, got {beta:g}")
    return float(beta)


def check_gamma(gamma: float) -> float:
    """``gamma`` if it is a number in [0, 1], else ConfigError (one line)."""
    _check(isinstance(gamma, (int, float)) and 0 <= gamma <= 1, f"gamma must be in {RANGES['gamma']}, got {gamma}")
    return float(gamma)


def parse_betas(text: str, name: str = "beta") -> tuple[float, ...]:
    """``"0.1,0.3,1"`` -> (0.1, 0.3, 1.0); ConfigError (one line, the field called ``name``)
    unless every β is allowed. Only commas separate (one may end the list): ``1;2`` or ``1,,2``
    is a typo, not a list, and is refused rather than read as some other list."""
    body = text.strip()
    parts = [p.strip() for p in (body[:-1] if body.endswith(",") else body).split(",")]
    if parts == [""]:
        raise ConfigError(f"give at least one {name} in {RANGES['beta']}, e.g. 0.1,1,10 (got {text!r})")
    if "" in parts:
        raise ConfigError(f"{name} {text.strip()!r} has an empty entry between commas: give values like 0.1,1,10")
    betas = []
    for part in parts:
        try:
            value = float(part)
        except ValueError:
            values = "betas" if name == "beta" else f"{name} values"
            allowed = RANGES["beta"]
            raise ConfigError(f"{name} {part!r} is not a number: give {values} in {allowed} like 0.1,1,10") from None
        betas.append(check_beta(value, name))
    return tuple(betas)


WHOLE_FIELDS = ("seeds", "episodes", "max_steps", "seed")
"""TrainConfig fields a form may hand over as floats: each must hold a whole number."""


def whole(name: str, value: float | str) -> int:
    """``value`` (a number, or text as typed) as an int if it is a whole number, else ConfigError
    naming the field ``name`` and quoting what was typed."""
    field_name = name.replace("_", " ")
    if isinstance(value, str):
        try:
            number = float(value.strip())
        except ValueError:
            raise ConfigError(f"{field_name} must be a whole number in {RANGES[name]}, got {value.strip()!r}") from None
    else:
        number = value
    if not math.isfinite(number) or number != int(number):
        shown = repr(value.strip()) if isinstance(value, str) else f"{value:g}"
        raise ConfigError(f"{field_name} must be a whole number in {RANGES[name]}, got {shown}")
    return int(number)


def configs_for(algos: Sequence[str], betas: str, base: dict) -> list[TrainConfig]:
    """One validated config per hard algorithm and one per β of ``betas`` (text, comma-separated)
    for soft Q, each with the fields of ``base``; ConfigError (one line, β named as the form's
    field is) on bad input."""
    if not algos:
        raise ConfigError("pick at least one algorithm")
    beta_values = parse_betas(betas, "β") if "soft" in algos else (1.0,)
    base = {k: whole(k, v) if k in WHOLE_FIELDS and v is not None else v for k, v in base.items()}
    return [
        TrainConfig(algo=algo, beta=beta, **base).validate()
        for algo in algos
        for beta in (beta_values if algo == "soft" else (1.0,))
    ]


def _check(ok: bool, message: str) -> None:
    if not ok:
        raise ConfigError(message)
