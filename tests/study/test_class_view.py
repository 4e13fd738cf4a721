"""The Class view tells a class of soft-optimal players from a class of ε-greedy ones: synthetic
players sampled at known β or ε, players as the units, the sign test checked with scipy."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import stats

from rlinf.core import demos
from rlinf.core.exact import solve
from rlinf.core.policy import softmax_policy
from rlinf.store.class_shares import ClassShares
from rlinf.store.runstore import RunStore
from rlinf.study import class_view as cv
from rlinf.study import rationality as R

GAMMA = 0.95
PLAYERS = 14
EPISODES = 12


def sampled(mdp, pi: np.ndarray, seed: int) -> list[demos.Demos]:
    """PLAYERS sets of EPISODES episodes each, one per player."""
    d = demos.sample(mdp, pi, episodes=PLAYERS * EPISODES, max_steps=40, seed=seed)
    sets = []
    for p in range(PLAYERS):
        keep = (d.episode >= p * EPISODES) & (d.episode < (p + 1) * EPISODES)
        table = {name: getattr(d, name)[keep] for name in ("episode", "t", "state", "action", "reward", "next_state")}
        table["episode"] = table["episode"] - p * EPISODES
        table["demo_id"] = np.full(int(keep.sum()), f"p{p}", dtype=object)
        sets.append(demos.Demos.from_table(table))
    return sets


@pytest.fixture(scope="module")
def classes(cliff_mdp):
    soft = softmax_policy(solve(cliff_mdp, "soft", beta=3.0, gamma=GAMMA).q)
    eps = 0.7 * R.greedy_policy(cliff_mdp.env_id, GAMMA, "split") + 0.3 / 4
    return {
        "soft": cv.players(cliff_mdp, sampled(cliff_mdp, soft, 11), GAMMA),
        "eps": cv.players(cliff_mdp, sampled(cliff_mdp, eps, 12), GAMMA),
    }


def test_a_soft_class_and_an_eps_greedy_class_are_told_apart(classes):
    soft, eps = cv.class_verdict(classes["soft"]), cv.class_verdict(classes["eps"])
    assert soft.word == "robust-soft" and eps.word == "robust-eps-greedy"
    covered = sum(p.comparison.soft.beta_low <= 3.0 <= p.comparison.soft.beta_high for p in classes["soft"])
    floor = int(stats.binom.ppf(0.005, PLAYERS, 0.95))  # fewer than this: coverage < 95%, at the 0.5% level
    assert covered >= floor  # each player's own 95% interval covers the true β = 3
    assert cv.headline(classes["soft"], soft).startswith(f"Over {sum(p.difference > 0 for p in classes['soft'])} of 14")


def test_players_are_the_units_of_a_sign_test_in_each_half(classes):
    for group in classes.values():
        v = cv.class_verdict(group)
        d = np.array([p.difference for p in group])
        for block, half in zip(v.blocks, (d[:7], d[7:]), strict=True):
            wins, losses = int((half > 0).sum()), int((half < 0).sum())
            assert (block.wins, block.losses) == (wins, losses)
            assert block.p == pytest.approx(stats.binomtest(wins, wins + losses).pvalue)
        rows = cv.table(group)
        assert rows["player"] == [f"player {i + 1}" for i in range(PLAYERS)] and len(rows["β̂ [95% interval]"]) == 14


def test_a_player_with_one_episode_is_left_out_and_few_players_say_too_few(classes, cliff_mdp):
    few = classes["soft"][:5]
    assert cv.class_verdict(few).word == "too-few"
    assert "too few players" in cv.headline(few, cv.class_verdict(few))
    one = sampled(cliff_mdp, softmax_policy(solve(cliff_mdp, "soft", beta=3.0, gamma=GAMMA).q), 3)[0]
    first = one.episode == 0
    single = demos.Demos.from_table(
        {n: getattr(one, n)[first] for n in ("demo_id", "episode", "t", "state", "action", "reward", "next_state")}
    )
    assert cv.players(cliff_mdp, [single], GAMMA) == []
    assert cv.headline(few, cv.class_verdict(few), left_out=1).endswith(
        "(1 more shared fewer than two episodes: left out)."
    )


def test_sharing_is_opt_in_per_browser_in_the_order_they_chose(tmp_path):
    with RunStore(tmp_path / "runs.sqlite") as runs:
        opt_in_and_out(ClassShares(runs))


def opt_in_and_out(shares: ClassShares) -> None:
    assert shares.owners() == []
    shares.set("browser-b", True)
    shares.set("browser-a", True)
    shares.set("browser-b", True)  # again: keeps its place
    assert shares.owners() == ["browser-b", "browser-a"] and shares.shared("browser-a")
    shares.set("browser-b", False)
    assert shares.owners() == ["browser-a"] and not shares.shared("browser-b")
