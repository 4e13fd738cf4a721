"""The fine-tuning's fast exact readings give the bits of the plain ones: the forward pass's
four-moves-at-once path (states whose moves are plain) against its move-by-move path, and the
one-pass greedy policies against ``policy_of`` under both tie rules."""

from __future__ import annotations

import numpy as np

from rlinf.core.mdp import compile_env, make_env
from rlinf.study.greedy_policies import greedy_policies
from rlinf.study.multigoal import ENV_ID, policy_of, policy_outcomes, variant_mdp


def test_plain_states_in_one_pass_give_the_move_by_move_sums() -> None:
    world = variant_mdp("east", 9)
    rng = np.random.default_rng(3)
    q = rng.normal(size=(6, world.n_states, 4)) * 4
    pi = np.concatenate([policy_of(q, True), policy_of(np.round(q), False, "split")])
    alone = policy_outcomes(world, pi, 200)  # every floor state is plain: one pass per state
    odd = rng.random(world.reward.shape) - 2.0  # a 13th lane paid differently everywhere: no state is plain
    rewards = np.concatenate([np.repeat(world.reward[..., None], len(pi), axis=-1), odd[..., None]], axis=-1)
    beside = policy_outcomes(world, np.concatenate([pi, pi[:1]]), 200, np.ascontiguousarray(rewards))
    for a, b in zip(alone, beside):
        assert a.tobytes() == b[: len(pi)].tobytes()


def test_a_slippery_world_takes_the_move_by_move_path_and_still_ends() -> None:
    world = compile_env(make_env(ENV_ID, size=5, is_slippery=True))
    pi = np.full((2, world.n_states, 4), 0.25)
    ret, length, ends = policy_outcomes(world, pi, 500)
    assert np.allclose(ends.sum(axis=1), 1.0) and np.all(length > 0) and ret[0] == ret[1]


def test_both_greedy_readings_in_one_pass_are_policy_of_bit_for_bit() -> None:
    rng = np.random.default_rng(0)
    for trial in range(50):
        shape = (int(rng.integers(1, 20)), int(rng.integers(1, 40)), int(rng.integers(1, 6)))
        q = rng.integers(-2, 2, size=shape) * rng.random()  # many exact ties
        if trial % 2:
            q = rng.normal(size=shape)
        first, split = greedy_policies(q)
        assert first.tobytes() == policy_of(q, False, "argmax").tobytes()
        assert split.tobytes() == policy_of(q, False, "split").tobytes()


def test_logsumexp_over_the_actions_keeps_the_bits_of_numpys_max() -> None:
    from rlinf.core.policy import logsumexp

    rng = np.random.default_rng(5)
    for trial in range(40):
        q = rng.normal(size=(int(rng.integers(1, 30)), int(rng.integers(1, 20)), 4)) * [0.01, 1.0, 80.0][trial % 3]
        q[..., trial % 4] = [-0.0, 0.0, -np.inf, 3.0][trial % 4]
        top = np.max(q, axis=-1, keepdims=True)
        top = np.where(np.isfinite(top), top, 0.0)
        plain = np.squeeze(top, -1) + np.log(np.sum(np.exp(q - top), axis=-1))
        assert logsumexp(q).tobytes() == plain.tobytes()
        with np.errstate(divide="ignore"):  # a column of -inf: log 0 on the other axis
            assert logsumexp(q[0], axis=0).tobytes() == logsumexp(q[0].T, axis=1).tobytes()
