"""The robustness study: perturbed worlds, exact chain evaluation, coverage, the CSV contract,
the CLI's bad input and the verdict's words."""

from __future__ import annotations

import csv
import json
import subprocess
from pathlib import Path

import numpy as np
import pytest

from rlinf.core.chain import capped, chains, discounted
from rlinf.core.config import TrainConfig
from rlinf.core.coverage import coverage
from rlinf.core.mdp import compile_env
from rlinf.core.perturb import KINDS, perturbed
from rlinf.study.replication import WORDS
from rlinf.study.robustness import RobustConfig, RobustResult, compare, robustness, verdict_json
from rlinf.study.robustness.verdict import EXACT_WORDS
from tests.cli_in_process import rlinf

GAMMA = 0.95
UP, RIGHT, DOWN, LEFT = range(4)


@pytest.fixture(scope="module")
def cliff():
    return compile_env("CliffWalking-v1")


def outcomes(mdp, s: int, a: int) -> dict[tuple[int, float, bool], float]:
    """(next state, reward, terminated) -> probability, outcome columns merged."""
    out: dict = {}
    for k in range(mdp.prob.shape[2]):
        if mdp.prob[s, a, k] > 0:
            key = (int(mdp.next_state[s, a, k]), float(mdp.reward[s, a, k]), bool(mdp.terminated[s, a, k]))
            out[key] = out.get(key, 0.0) + float(mdp.prob[s, a, k])
    return out


@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("p", [0.0, 0.05, 0.3, 0.5, 1.0])
def test_every_perturbed_row_and_start_sums_to_one(cliff, kind, p):
    mdp = perturbed(cliff, kind, p)
    np.testing.assert_allclose(mdp.prob.sum(axis=2), 1.0, atol=1e-12)
    assert mdp.start.sum() == pytest.approx(1.0) and mdp.start.min() >= 0


@pytest.mark.parametrize("kind", KINDS)
def test_p_zero_is_the_registered_world_itself(cliff, kind):
    mdp = perturbed(cliff, kind, 0.0)
    for name in ("prob", "next_state", "reward", "terminated", "start"):
        np.testing.assert_array_equal(getattr(mdp, name), getattr(cliff, name), err_msg=name)


def test_slip_moves_to_each_other_direction_with_a_third_of_p(cliff):
    mdp = perturbed(cliff, "slip", 0.3)
    # (2, 1) = state 25, right of the start column, above the cliff: down falls (-100, back to 36)
    assert outcomes(mdp, 25, RIGHT) == pytest.approx(
        {(26, -1.0, False): 0.7, (13, -1.0, False): 0.1, (36, -100.0, False): 0.1, (24, -1.0, False): 0.1}
    )
    # (2, 11) = state 35: down enters the goal and ends; right bumps the edge and stays
    assert outcomes(mdp, 35, DOWN) == pytest.approx(
        {(47, -1.0, True): 0.7, (23, -1.0, False): 0.1, (35, -1.0, False): 0.1, (34, -1.0, False): 0.1}
    )


def test_wind_replaces_the_move_by_one_row_down(cliff):
    mdp = perturbed(cliff, "wind", 0.2)
    assert outcomes(mdp, 25, RIGHT) == pytest.approx({(26, -1.0, False): 0.8, (36, -100.0, False): 0.2})
    assert outcomes(mdp, 13, UP) == pytest.approx({(1, -1.0, False): 0.8, (25, -1.0, False): 0.2})
    assert outcomes(mdp, 13, DOWN) == {(25, -1.0, False): 1.0}  # choosing down: no change


def test_moved_start_draws_a_floor_cell_with_probability_p(cliff):
    mdp = perturbed(cliff, "start", 0.37)
    floor = 48 - 10 - 1  # not the ten cliff cells, not the goal
    assert mdp.start[36] == pytest.approx(0.63 + 0.37 / floor)
    assert mdp.start[0] == pytest.approx(0.37 / floor) and mdp.start[35] == pytest.approx(0.37 / floor)
    assert mdp.start[37] == 0 and mdp.start[47] == 0
    np.testing.assert_array_equal(mdp.prob, cliff.prob)


def draw(rng: np.random.Generator, p: np.ndarray) -> np.ndarray:
    """One index per row of the probabilities float[N, K], by inverting each row's CDF."""
    return np.minimum((np.cumsum(p, axis=1) < rng.random((len(p), 1))).sum(axis=1), p.shape[1] - 1)


def test_discounted_and_capped_returns_match_a_monte_carlo_written_here(cliff):
    mdp = perturbed(cliff, "slip", 0.2)
    rng = np.random.default_rng(7)
    pi = rng.dirichlet(np.ones(4), size=48)
    pi[:, RIGHT] += 2.0  # mostly right, so episodes end often enough to sample
    pi[24:36, DOWN] += 1.0
    pi /= pi.sum(axis=1, keepdims=True)
    c = chains(mdp, pi[None])
    value, _ = discounted(c, mdp.start, GAMMA)
    cap = 40
    cut_return, p_cut = capped(c, mdp.start, cap)
    n = 6000  # episodes, sampled side by side: step t of every episode still going at once
    disc, undisc = np.zeros(n), np.zeros(n)
    s, going = np.full(n, 36), np.ones(n, dtype=bool)
    for t in range(cap):
        i = np.flatnonzero(going)
        a = draw(rng, pi[s[i]])
        k = draw(rng, mdp.prob[s[i], a])
        r = mdp.reward[s[i], a, k]
        disc[i] += GAMMA**t * r
        undisc[i] += r
        going[i[mdp.terminated[s[i], a, k]]] = False
        s[i] = mdp.next_state[s[i], a, k]
    cut = int(going.sum())
    # the discounted sum past step 40 is at most 100·γ^40/(1−γ) in size: bound it instead of sampling it
    tail = 100 * GAMMA**cap / (1 - GAMMA)
    assert abs(value[0] - disc.mean()) < 4 * disc.std() / np.sqrt(n) + tail
    assert abs(cut_return[0] - undisc.mean()) < 4 * undisc.std() / np.sqrt(n)
    assert abs(p_cut[0] - cut / n) < 4 * np.sqrt(p_cut[0] * (1 - p_cut[0]) / n) + 1e-3


def test_capped_return_of_a_loop_is_the_cap_times_its_step_cost(cliff):
    pi = np.zeros((48, 4))
    pi[:, UP] = 1.0  # from the start: up, up, up, then bump the top edge for ever
    c = chains(cliff, pi[None])
    for cap in (1, 2, 3, 1000, 10_000, 12_345):
        ret, cut = capped(c, cliff.start, cap)
        assert ret[0] == pytest.approx(-cap) and cut[0] == pytest.approx(1.0)
    value, _ = discounted(c, cliff.start, GAMMA)
    assert value[0] == pytest.approx(-1 / (1 - GAMMA))


def edge_path() -> np.ndarray:
    """Up from the start, right along the cliff's edge, down into the goal."""
    pi = np.zeros((48, 4))
    pi[:, RIGHT] = 1.0
    pi[36] = np.eye(4)[UP]
    pi[35] = np.eye(4)[DOWN]
    return pi


def test_the_edge_path_is_optimal_and_its_coverage_is_solved_by_hand(cliff):
    c = chains(cliff, edge_path()[None])
    value, occupancy = discounted(c, cliff.start, GAMMA)
    steps = GAMMA ** np.arange(13)
    assert value[0] == pytest.approx(-steps.sum())
    ret, cut = capped(c, cliff.start, 10_000)
    assert ret[0] == pytest.approx(-13) and cut[0] == 0
    cells = coverage(cliff, occupancy)
    share = steps / steps.sum()
    assert cells["occupancy_entropy"][0] == pytest.approx(-(share * np.log(share)).sum())
    assert cells["visited_fraction"][0] == pytest.approx(13 / 37)
    # the path's cells touch the cliff (distance 1) but its corners (2, 0) and (2, 11), two cells off
    distance = np.array([1, 2] + [1] * 10 + [2], dtype=float)
    assert cells["cliff_distance"][0] == pytest.approx(share @ distance)


@pytest.fixture(scope="module")
def small():
    config = RobustConfig(betas=(10.0,), seeds=2, replicates=1, ps=(0.0, 0.5), train=TrainConfig(episodes=60))
    return robustness(config)


ROBUST_CSV = (
    "env,agent,algo,beta,ties,seed,kind,p,gamma,cap,expected_return,optimum,regret,capped_return,capped_optimum,"
    "capped_regret,p_cut,optimum_p_cut,occupancy_entropy,visited_fraction,cliff_distance,p_goal,policy_id"
)


def test_the_table_has_the_documented_columns_one_row_per_agent_seed_kind_p(small):
    table = small.table()
    assert ",".join(table) == ROBUST_CSV
    agents = ["q-split", "q-first", "sarsa-split", "sarsa-first", "soft-b10"]
    assert len(table["agent"]) == len(agents) * 2 * 3 * 2
    assert sorted(set(table["agent"])) == sorted(agents)
    np.testing.assert_allclose(table["regret"], table["optimum"] - table["expected_return"])
    np.testing.assert_allclose(table["capped_regret"], table["capped_optimum"] - table["capped_return"])
    assert table["regret"].min() > -1e-9  # nobody beats value iteration
    base = table["p"] == 0
    np.testing.assert_allclose(table["optimum"][base], -(GAMMA ** np.arange(13)).sum())
    np.testing.assert_allclose(table["capped_optimum"][base], -13.0)
    assert (
        set(table["ties"][table["algo"] == "soft"]) == {""} and np.isnan(table["beta"][table["algo"] != "soft"]).all()
    )


def run_cli(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    """``python -m rlinf robust ARGS`` in ``cwd`` (called in this process: tests/cli_in_process.py)."""
    return rlinf(cwd, "robust", *args)


def test_cli_writes_the_csv_and_prints_the_json_verdict(tmp_path):
    out = tmp_path / "robust.csv"
    root = Path(__file__).resolve().parents[2]
    done = run_cli(
        "--seeds", "2", "--replicates", "2", "--betas", "10", "--episodes", "60", "--ps", "0,0.5",
        "--kinds", "slip", "--out", str(out), "--json", cwd=root,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    with out.open() as f:
        rows = list(csv.reader(f))
    assert ",".join(rows[0]) == ROBUST_CSV and len(rows) == 1 + 5 * 4 * 1 * 2
    verdict = json.loads(done.stdout)
    words = {w.format(a=c["a"], b=c["b"]) for c in verdict["comparisons"] for w in WORDS} | set(EXACT_WORDS)
    assert {c["word"] for c in verdict["comparisons"]} <= words
    assert all({"unit", "distinct_policies", "reaches_goal", "excluded"} <= set(c) for c in verdict["comparisons"])
    mech = verdict["mechanism"]
    assert {(m["kind"], m["convention"], m["ties"]) for m in mech} == {
        ("slip", conv, t) for conv in ("discounted", "capped") for t in ("split", "first")
    }
    assert all({"rho", "n", "low", "high", "p", "agents"} <= set(m["coverage_goal_reaching"]) for m in mech)
    exact = [c for c in verdict["comparisons"] if c["unit"] == "exact"]
    assert all(c["word"] in EXACT_WORDS and "p" not in c["overall"] for c in exact)
    assert all(c["distinct_policies"] == {c["a"]: 1, c["b"]: 1} for c in exact)
    first = next(c for c in verdict["comparisons"] if c["unit"] == "seed" and c["policies"] == "all")
    assert {"word", "from_p", "overall", "levels"} <= set(first)
    assert {"seeds", "p", "word"} <= set(first["overall"]["blocks"][0])
    assert [b["seeds"] for b in first["overall"]["blocks"]] == [[0, 1], [2, 3]]
    assert {"estimate", "low", "high"} <= set(first["overall"])


@pytest.mark.parametrize(
    "args,says",
    [
        (["--env", "Taxi-v3"], "robustness runs on the grid worlds"),
        (["--env", "os:system"], "robustness runs on the grid worlds"),
        (["--ps", "0,abc"], "perturbation level 'abc' is not a number"),
        (["--ps", "0.5,0.1"], "increasing"),
        (["--ps", "0,0.7"], "in [0, 0.6]"),
        (["--kinds", "slip,rain"], "kinds must be distinct names among slip, wind, start"),
        (["--betas", "0"], "beta must be in"),
        (["--seeds", "0"], "seeds x replicates"),
        (["--seeds", "600"], "seeds x replicates must be in 1..1,000"),
        (["--seeds", "many"], "invalid int value"),
    ],
)
def test_cli_bad_input_exits_2_with_one_line(tmp_path, args, says):
    done = run_cli(*args, "--out", str(tmp_path / "x.csv"), cwd=Path(__file__).resolve().parents[2])
    assert done.returncode == 2 and says in done.stderr and done.stderr.count("\n") == 1, done.stderr
    assert not (tmp_path / "x.csv").exists()


def synthetic(returns_a: np.ndarray, returns_b: np.ndarray, seeds: int = 6, replicates: int = 2) -> RobustResult:
    """A result whose soft-b3 and q-split returns are given ([seeds, ps]); no training."""
    config = RobustConfig(betas=(3.0,), seeds=seeds, replicates=replicates, kinds=("slip",), ps=(0.0, 0.1, 0.2))
    agents = config.agents
    shape = (len(agents), seeds * replicates, 1, 3)
    measures = {"expected_return": np.zeros(shape), "capped_return": np.zeros(shape)}
    names = [a.name for a in agents]
    for name, values in (("soft-b3", returns_a), ("q-split", returns_b)):
        measures["expected_return"][names.index(name), :, 0, :] = values
    return RobustResult(config, agents, measures, cap=10_000)


def test_the_verdict_says_from_which_p_on_and_in_how_many_seeds():
    b = np.zeros((12, 3))
    a = np.array([[0.0, 1.0, 2.0]] * 12)  # a loses less from p = 0.1 on, in every seed
    cmp = compare(synthetic(a, b), "soft-b3", "q-split", "slip", "discounted")
    assert cmp.overall.word == "robust-soft-b3" and cmp.from_p == 0.1 and cmp.against_p is None
    assert cmp.sentence() == (
        "slip, discounted return: soft-b3 loses less than q-split on average over p > 0 in 12/12 seeds, significant "
        "in every one of 2 blocks of 6 seeds (distinct policies: soft-b3 12, q-split 12); at every level from "
        "p = 0.1 on it loses less, in every block."
    )


def test_blocks_that_disagree_are_inconclusive_and_ties_are_too_few():
    a = np.zeros((12, 3))
    a[:6, 1:] = 1.0  # better in the first block only
    a[6:, 1:] = -1.0  # worse in the second
    cmp = compare(synthetic(a, np.zeros((12, 3))), "soft-b3", "q-split", "slip", "discounted")
    assert cmp.overall.word == "inconclusive" and cmp.from_p is None and cmp.against_p is None
    assert "the 2 blocks of 6 seeds disagree" in cmp.sentence()
    same = compare(synthetic(np.zeros((12, 3)), np.zeros((12, 3))), "soft-b3", "q-split", "slip", "discounted")
    assert same.overall.word == "too-few" and "too few seeds" in same.sentence()


def test_verdict_json_covers_both_readings_tie_rules_and_conventions(small):
    data = verdict_json(small)
    keys = {(c["reading"], c["b"], c["convention"]) for c in data["comparisons"]}
    assert keys == {
        (r, f"q-{t}", conv)
        for r in ("level", "change")
        for t in ("split", "first")
        for conv in ("discounted", "capped")
    }


def test_the_change_reading_credits_an_agent_that_degrades_more_slowly():
    q = np.array([[0.0, -10.0, -20.0]] * 12)  # best on the training world, falls fast
    soft = np.array([[-15.0, -18.0, -21.0]] * 12)  # worse at every p, but falls slowly
    level = compare(synthetic(soft, q), "soft-b3", "q-split", "slip", "discounted", "level")
    change = compare(synthetic(soft, q), "soft-b3", "q-split", "slip", "discounted", "change")
    assert level.overall.word == "robust-q-split" and level.against_p == 0.0 and level.from_p is None
    assert change.overall.word == "robust-soft-b3" and change.from_p == 0.1
    assert change.levels[0][1].word == "too-few"  # at p = 0 every change is 0: nothing to test
    assert change.sentence().startswith("slip, discounted return, change from each agent's own p = 0: soft-b3 loses")
    steady = np.array([[-5.0, -15.0, -25.0]] * 12)  # worse and falling as fast: level says q, change says neither
    assert (
        compare(synthetic(steady, q), "soft-b3", "q-split", "slip", "discounted", "level").overall.word
        == "robust-q-split"
    )
    assert compare(synthetic(steady, q), "soft-b3", "q-split", "slip", "discounted", "change").overall.word == "too-few"


def test_the_figure_draws_a_band_per_agent_and_the_optimum(small):
    from rlinf.viz.robust_figures import robust_figure

    agents = ["q-split", "soft-b10"]
    fig = robust_figure(
        small.config.ps,
        small.series("slip", "expected_return", agents),
        kind="slip",
        measure="expected_return",
        optimum=small.optimum_line("slip", "expected_return"),
    )
    lines = {t.name: t for t in fig.data if t.mode == "lines+markers"}
    assert list(lines) == [*agents, "optimum (exact)"]
    np.testing.assert_allclose(lines["q-split"].y, small.metric("q-split", "slip", "expected_return").mean(axis=0))
    np.testing.assert_allclose(lines["optimum (exact)"].y, small.metric("q-split", "slip", "optimum")[0])
    assert len(fig.data) == 2 * len(agents) + 1  # a band trace under each agent's line
    assert fig.layout.xaxis.title.text == "slip probability p"
    drawn = robust_figure(
        small.config.ps, small.series("slip", "expected_return", agents), kind="slip", measure="expected_return",
        exact=["soft-b10"],
    )  # fmt: skip
    assert len(drawn.data) == 2 * len(agents) - 1  # no band for the agent with one policy in every seed
    assert drawn.layout.title.text.endswith("exact, one policy in every seed: soft-b10")


@pytest.mark.parametrize("kind,p", [("slip", 0.05), ("slip", 0.5), ("wind", 0.2), ("wind", 0.5)])
@pytest.mark.parametrize("gamma", [GAMMA, 1.0])
def test_policy_iteration_agrees_with_value_iteration(cliff, kind, p, gamma):
    from rlinf.core.chain import policy_iteration
    from rlinf.core.exact import solve

    mdp = perturbed(cliff, kind, p)
    reference = solve(mdp, "hard", gamma=gamma, tol=1e-13)
    v, pi = policy_iteration(mdp, gamma, solve(mdp, "hard", gamma=gamma, tol=1e-4).pi)
    np.testing.assert_allclose(v, reference.v, rtol=1e-7, atol=1e-7)
    c = chains(mdp, pi[None])
    if gamma < 1:  # the policy it returns achieves V*
        np.testing.assert_allclose(discounted(c, mdp.start, gamma)[0][0], mdp.start @ reference.v, rtol=1e-9)


def test_on_a_strong_wind_the_discounted_optimum_never_reaches_the_goal(cliff):
    from rlinf.study.robustness.evaluate import optimum

    best, capped_best, cut = optimum(perturbed(cliff, "wind", 0.5), "wind", 0.5, GAMMA, 10_000)
    assert best == pytest.approx(-1 / (1 - GAMMA)) and cut == pytest.approx(1.0)  # a step cost for ever
    assert -10_000 < capped_best < -13  # the undiscounted optimum arrives, slowly
    best, _, cut = optimum(perturbed(cliff, "wind", 0.1), "wind", 0.1, GAMMA, 10_000)
    assert best > -1 / (1 - GAMMA) and cut == 0.0


def test_optimum_loops_from_reads_the_optimum_cut_column(small):
    assert small.optimum_loops_from("slip") is None
    wind = RobustConfig(betas=(10.0,), seeds=1, replicates=1, kinds=("wind",), ps=(0.0, 0.2, 0.5))
    result = RobustResult(wind, wind.agents, {"optimum_p_cut": np.array([0.0, 0.0, 1.0])[None, None, None]}, 10_000)
    assert result.optimum_loops_from("wind") == 0.5


def coverage_result(regret: dict, entropy: dict) -> RobustResult:
    """q-split, sarsa-split, soft-b3 with given mean regrets (p > 0) and occupancy entropies (p = 0)."""
    config = RobustConfig(betas=(3.0,), seeds=2, replicates=1, kinds=("slip",), ps=(0.0, 0.2))
    names = [a.name for a in config.agents]
    shape = (len(names), 2, 1, 2)
    measures = {m: np.zeros(shape) for m in ("regret", "occupancy_entropy", "cliff_distance")}
    for name in regret:
        i = names.index(name)
        measures["regret"][i, :, 0, 1] = regret[name]
        measures["occupancy_entropy"][i, :, 0, 0] = entropy[name]
        measures["cliff_distance"][i, :, 0, 0] = 1.0
    return RobustResult(config, config.agents, measures, cap=10_000)


def test_the_mechanism_states_n_and_its_interval_and_never_a_word_from_three_agents():
    from scipy import stats

    from rlinf.study.robustness import mechanism, mechanism_measures

    agrees = coverage_result(
        {"q-split": 9.0, "sarsa-split": 5.0, "soft-b3": 1.0}, {"q-split": 1.0, "sarsa-split": 2.0, "soft-b3": 3.0}
    )
    text = mechanism(agrees, "slip", "discounted", "split")
    assert "the agent that loses least over p > 0 is soft-b3 (mean regret 1)" in text
    assert "+1.00 over n = 3 agents (no interval" in text
    assert text.endswith("the data cannot say whether wider coverage is why an agent loses less.")
    m = mechanism_measures(agrees, "slip", "discounted", "split")["all"]["coverage"]
    want = stats.spearmanr([1.0, 2.0, 3.0], [-9.0, -5.0, -1.0])
    assert m.rho == pytest.approx(want.statistic) and m.n == 3
    exact = stats.permutation_test(
        ([1.0, 2.0, 3.0], [-9.0, -5.0, -1.0]),
        lambda x, y: stats.spearmanr(x, y).statistic,
        permutation_type="pairings",
        n_resamples=np.inf,
    )
    assert m.p == pytest.approx(exact.pvalue)


def test_policies_evaluated_in_batches_get_the_same_numbers_as_all_at_once(cliff):
    from rlinf.study.robustness.evaluate import CHAIN_BATCH, _batched, goal_probability

    mdp = perturbed(cliff, "wind", 0.3)
    pi = np.random.default_rng(3).dirichlet(np.ones(4), size=(CHAIN_BATCH + 7, 48))
    c = chains(mdp, pi)
    whole = (*discounted(c, mdp.start, GAMMA), *capped(c, mdp.start, 500), goal_probability(mdp, pi, c, 500))
    for got, want in zip(_batched(mdp, pi, GAMMA, 500), whole, strict=True):
        np.testing.assert_allclose(got, want, rtol=1e-12)
