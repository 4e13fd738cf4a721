"""Properties over random configurations (hypothesis): finite numbers, proper policies,
chunking and seed blocks that change nothing, and validation that only ever says ConfigError,
also through the CLI (exit 2, one line, nothing written) and RunManager.start (nothing started)."""

from __future__ import annotations

import contextlib
import io
import math
import os
import tempfile
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from rlinf.cli import main
from rlinf.core.algorithms import AgentState, DivergenceError, train_chunk
from rlinf.core.config import ALGOS, ConfigError, TrainConfig
from rlinf.core.envs import CellEdit
from rlinf.core.mdp import TabularMDP, compile_env
from rlinf.core.policy import entropy, greedy_policy, softmax_policy
from rlinf.core.training import hyper_of
from rlinf.live import RunManager
from rlinf.store.runstore import RunStore

ENVS = ("CliffWalking-v1", "CliffWalkingSlippery-v1", "FrozenLake-v1", "rlinf/MultiGoal-v0")
_MODELS: dict[str, TabularMDP] = {}
SETTINGS = settings(max_examples=30, deadline=None, database=None, suppress_health_check=[HealthCheck.too_slow])


def model(env: str) -> TabularMDP:
    if env not in _MODELS:
        _MODELS[env] = compile_env(env)
    return _MODELS[env]


unit = st.floats(0.0, 1.0)
configs = st.builds(
    TrainConfig,
    env=st.sampled_from(ENVS),
    algo=st.sampled_from(ALGOS),
    episodes=st.integers(1, 30),
    seeds=st.integers(1, 3),
    seed=st.integers(0, 2**40),
    alpha=st.floats(0.0, 1.0, exclude_min=True),
    gamma=unit,
    eps_start=unit,
    eps_end=unit,
    eps_decay=st.floats(0.0, 0.2),
    beta=st.floats(-3.0, 4.0).map(lambda x: 10.0**x),
    max_steps=st.integers(1, 200),
)


def run(config: TrainConfig, sizes: list[int]) -> tuple[AgentState, list]:
    mdp = model(config.env)
    state = AgentState.fresh(mdp, config.seed_list)
    hyper = hyper_of(config, mdp)
    return state, [train_chunk(mdp, state, hyper, n) for n in sizes]


@SETTINGS
@given(configs)
def test_everything_stays_finite_and_policies_are_distributions(config):
    config.validate()
    state, (result,) = run(config, [config.episodes])
    assert np.isfinite(state.q).all()
    assert np.isfinite(result.returns).all() and np.isfinite(result.entropy).all()
    n_a = state.q.shape[2]
    assert (result.entropy >= -1e-12).all() and (result.entropy <= math.log(n_a) + 1e-9).all()
    assert (result.lengths >= 1).all() and (result.lengths <= config.max_steps).all()
    assert state.visits.sum() == result.lengths.sum()
    for pi in (greedy_policy(state.q), softmax_policy(state.q)):
        assert np.isfinite(pi).all() and (pi >= 0).all()
        np.testing.assert_allclose(pi.sum(axis=-1), 1.0, atol=1e-12)
        assert np.isfinite(entropy(pi)).all()


@SETTINGS
@given(configs, st.data())
def test_chunked_equals_unchunked(config, data):
    cut1 = data.draw(st.integers(0, config.episodes))
    cut2 = data.draw(st.integers(cut1, config.episodes))
    whole, (one,) = run(config, [config.episodes])
    parts, chunks = run(config, [cut1, cut2 - cut1, config.episodes - cut2])
    np.testing.assert_array_equal(whole.q, parts.q)
    np.testing.assert_array_equal(whole.rng, parts.rng)
    np.testing.assert_array_equal(whole.visits, parts.visits)
    for field in ("returns", "lengths", "truncated", "entropy"):
        np.testing.assert_array_equal(getattr(one, field), np.concatenate([getattr(c, field) for c in chunks], axis=1))
    np.testing.assert_array_equal(one.epsilon, np.concatenate([c.epsilon for c in chunks]))


@SETTINGS
@given(configs.filter(lambda c: c.seeds > 1), st.data())
def test_seed_block_equals_single_seed(config, data):
    j = data.draw(st.integers(0, config.seeds - 1))
    many, (r_many,) = run(config, [config.episodes])
    one, (r_one,) = run(config.with_(seeds=1, seed=config.seed + j), [config.episodes])
    np.testing.assert_array_equal(many.q[j], one.q[0])
    np.testing.assert_array_equal(many.rng[j], one.rng[0])
    np.testing.assert_array_equal(r_many.returns[j], r_one.returns[0])
    np.testing.assert_array_equal(r_many.lengths[j], r_one.lengths[0])


# -- validation --------------------------------------------------------------------------------

nonfinite = st.sampled_from([math.nan, math.inf, -math.inf])
below_zero = st.floats(max_value=-5e-324)  # not -0.0, which is a valid 0
above_one = st.floats(min_value=1.0, exclude_min=True)
bad_field = st.one_of(
    st.tuples(st.just("algo"), st.text(max_size=12).filter(lambda s: s not in ALGOS)),
    st.tuples(st.just("episodes"), st.integers(max_value=0)),
    st.tuples(st.just("seeds"), st.integers(max_value=0)),
    st.tuples(st.just("seed"), st.integers(max_value=-1)),
    st.tuples(st.just("alpha"), st.one_of(st.floats(max_value=0.0), above_one, nonfinite)),
    st.tuples(st.just("gamma"), st.one_of(below_zero, above_one, nonfinite)),
    st.tuples(st.just("eps_start"), st.one_of(below_zero, above_one, nonfinite)),
    st.tuples(st.just("eps_end"), st.one_of(below_zero, above_one, nonfinite)),
    st.tuples(st.just("eps_decay"), st.one_of(below_zero, nonfinite)),
    st.tuples(st.just("beta"), st.one_of(st.floats(max_value=0.0), nonfinite)),
    st.tuples(st.just("max_steps"), st.integers(max_value=0)),
)


@settings(max_examples=300, deadline=None, database=None)
@given(configs, st.lists(bad_field, min_size=1, max_size=3))
@example(TrainConfig(), [("eps_decay", math.inf)])  # ε would be 0·inf = NaN at episode 0
@example(TrainConfig(), [("alpha", math.nan)])
@example(TrainConfig(), [("beta", math.inf)])
@example(TrainConfig(), [("algo", "q\nsoft")])
def test_invalid_configs_raise_one_line_config_error(config, bad):
    broken = config.with_(**dict(bad))
    try:
        broken.validate()
    except ConfigError as exc:
        message = str(exc)
        assert message and len(message.splitlines()) == 1 and "\n" not in message
    else:
        raise AssertionError(f"accepted {bad}")


@SETTINGS
@given(configs)
def test_valid_configs_validate(config):
    assert config.validate() is config


# -- invalid input through the CLI and the dashboard's RunManager --------------------------------

FLAGS = {
    "algo": "--algo",
    "episodes": "--episodes",
    "seeds": "--seeds",
    "seed": "--seed",
    "alpha": "--alpha",
    "gamma": "--gamma",
    "eps_start": "--eps-start",
    "eps_end": "--eps-end",
    "eps_decay": "--eps-decay",
    "beta": "--beta",
    "max_steps": "--max-steps",
}
bad_world = st.one_of(
    st.tuples(st.just("env"), st.sampled_from(["NoSuchEnv-v0", "CartPole-v1", "nosuchmodule:Env-v0", ""])),
    st.tuples(
        st.just("edits"),
        st.sampled_from(
            [
                (CellEdit(10**6, "cliff"),),  # no such cell
                (CellEdit(5, "wall"), CellEdit(5, "reward", -3.0)),
            ]
        ),
    ),
)


def cli(argv: list[str]) -> tuple[int, str, str]:
    """``python -m rlinf`` in this process (a subprocess per example would take minutes)."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            code = main(argv)
        except SystemExit as exc:  # argparse's own errors
            code = exc.code
    return code, out.getvalue(), err.getvalue()


def train_argv(config: TrainConfig, out: Path, **override) -> list[str]:
    values = {name: getattr(config, name) for name in FLAGS} | override
    return ["train", f"--env={config.env}", f"--out={out}"] + [
        f"{FLAGS[name]}={value!r}" if isinstance(value, float) else f"{FLAGS[name]}={value}"
        for name, value in values.items()
    ]


@settings(max_examples=100, deadline=None, database=None)
@given(configs, st.lists(bad_field, min_size=1, max_size=3))
def test_invalid_configs_through_the_cli_exit_2_with_one_line_and_write_nothing(config, bad):
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.monotonic()
        code, out, err = cli(train_argv(config, Path(tmp) / "e.csv", **dict(bad)))
        assert time.monotonic() - t0 < 10  # refused up front, never trained
        assert code == 2 and out == ""
        assert len(err.strip().splitlines()) == 1 and "error" in err, err
        assert os.listdir(tmp) == []


@pytest.mark.parametrize("name", ["seed", "max_steps"])
def test_integers_beyond_int64_through_the_cli_exit_2(name):
    with tempfile.TemporaryDirectory() as tmp:
        config = TrainConfig(episodes=3, max_steps=20)
        code, out, err = cli(train_argv(config, Path(tmp) / "e.csv", **{name: 2**63}))
        assert code == 2 and len(err.strip().splitlines()) == 1 and os.listdir(tmp) == []


@settings(max_examples=100, deadline=None, database=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(configs, st.lists(st.one_of(bad_field, bad_world), min_size=1, max_size=3))
def test_invalid_configs_through_run_manager_start_nothing(tmp_path, config, bad):
    with RunStore(tmp_path / "runs.sqlite") as store:
        manager = RunManager(store=store)
        threads = threading.active_count()
        try:
            manager.start(config.with_(**dict(bad)))
        except ValueError as exc:  # ConfigError, EnvError or a refused world edit
            message = str(exc)
            assert message and "\n" not in message
        else:
            manager.stop_all()
            raise AssertionError(f"started {bad}")
        assert manager.runs() == [] and store.list_runs() == []
        assert threading.active_count() == threads


@SETTINGS
@given(configs.map(lambda c: c.with_(algo="soft")), st.floats(1e-300, 1.7e308))
def test_any_finite_beta_gives_finite_numbers_or_a_clear_divergence_error(config, beta):
    mdp = model(config.env)
    state = AgentState.fresh(mdp, config.seed_list)
    before = state.copy()
    try:
        result = train_chunk(mdp, state, hyper_of(config.with_(beta=beta), mdp), config.episodes)
    except DivergenceError as exc:
        assert "overflowed" in str(exc) and "\n" not in str(exc)
        np.testing.assert_array_equal(state.q, before.q)  # the failed chunk left no trace
        assert state.episode == 0
    else:
        assert np.isfinite(state.q).all() and np.isfinite(result.returns).all()
