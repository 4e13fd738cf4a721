"""The "Watch the solvers" page headless (AppTest): step, play, jump and reset, each method's
grid read back from its chart and checked against solve, and a stored learner beside them."""

from __future__ import annotations

import base64
import json

import numpy as np
import pytest
from streamlit.testing.v1 import AppTest

from rlinf.core.config import TrainConfig
from rlinf.core.dp_steps import record
from rlinf.core.envs import CellEdit
from rlinf.core.exact import solve
from rlinf.core.policy import logsumexp
from rlinf.core.training import build_mdp
from rlinf.store.catalog import open_store
from rlinf.store.saving import train_and_save
from tests.dashboard.test_pages_multigoal import unescaped

PAGE = "pages/dp_steps.py"
METHODS = ("hard", "soft", "posterior")


def array(values) -> np.ndarray:
    """A plotly array from a chart spec: a (nested) list, or plotly's base64 typed-array form."""
    if isinstance(values, dict):
        flat = np.frombuffer(base64.b64decode(values["bdata"]), dtype=values["dtype"]).astype(np.float64)
        return flat.reshape([int(n) for n in str(values.get("shape", len(flat))).split(",")])
    return np.array(values, dtype=np.float64)


def charts(at: AppTest) -> list[dict]:
    return [json.loads(c.proto.spec) for c in at.get("plotly_chart")]


def grid_values(spec: dict) -> np.ndarray:
    """V per state as drawn: the heatmap's z, row by row (NaN on masked cells)."""
    return array(next(t for t in spec["data"] if t["type"] == "heatmap")["z"]).ravel()


def shown(at: AppTest) -> tuple[int, int]:
    return at.session_state["dp-n"], at.session_state["dp-k"]


def test_step_jump_reset_on_the_slippery_cliff(open_page, slippery_mdp):
    at = open_page(PAGE)
    assert at.selectbox(key="dp-env").value == "CliffWalkingSlippery-v1" and at.number_input(key="dp-beta").value == 10
    assert len(at.get("latex")) == 3 and shown(at) == (0, 0)
    assert len(charts(at)) == 4  # three grids and the convergence curve; no learner chosen
    assert all(np.nansum(np.abs(grid_values(c))) == 0 for c in charts(at)[:3])  # V_0 = 0
    assert any(c.value.startswith("The three solvers below are solved corrected") for c in at.caption)
    # the page's answer first: sweeps to settle, counted here from the solvers' own residuals
    settle = {}
    for m in METHODS:
        rec = record(slippery_mdp, m, beta=10.0, gamma=0.95, max_sweeps=5000)  # the page's MAX_SWEEPS
        settle[m] = next(k + 1 for k, r in enumerate(rec.delta[1:].max(axis=1)) if r <= 1e-6)
    assert unescaped(at.subheader[0].value) == (
        "On CliffWalkingSlippery-v1 at β = 10, γ = 0.95, the backups settle (largest change at most 1e-06): "
        f"value iteration after {settle['hard']:,}, soft value iteration after {settle['soft']:,} and the exact "
        f"posterior after {settle['posterior']:,} sweeps."
    )
    for element in [*at.caption, *at.subheader, *at.markdown]:
        assert len(unescaped(element.value).split()) <= 80, element.value  # no paragraph over 80 words

    at.button(key="dp-step").click().run()
    at.button(key="dp-step").click().run()
    assert not at.exception and shown(at) == (2, 2)
    hard = grid_values(charts(at)[0])
    live = ~slippery_mdp.grid.unreachable & ~slippery_mdp.terminal
    assert np.all(hard[live] < -1) and np.all(hard[live] >= -2)  # two sweeps: two steps of cost at most
    assert "Sweep 2 of 2 computed" in [c.value for c in at.caption]

    at.button(key="dp-jump").click().run()
    assert not at.exception
    n, k = shown(at)
    sols = {m: solve(slippery_mdp, m, beta=10.0, gamma=0.95) for m in METHODS}
    assert n == k == max(s.iterations for s in sols.values())
    for spec, m in zip(charts(at)[:3], METHODS):
        unit = 1.0 if m == "hard" else 10.0
        expected = np.where(slippery_mdp.grid.unreachable, np.nan, sols[m].v / unit)
        np.testing.assert_allclose(grid_values(spec), expected, rtol=1e-12, atol=1e-12)
        assert f"sweep {sols[m].iterations}" in spec["layout"]["title"]["text"]
    curve = charts(at)[3]
    assert curve["layout"]["yaxis"]["type"] == "log"
    assert [len(array(t["y"])) for t in curve["data"]] == [s.iterations for s in sols.values()]
    captions = [c.value for c in at.caption]
    assert any(f"converged at sweep {sols['posterior'].iterations}" in c for c in captions)

    at.slider(key="dp-k").set_value(5).run()
    assert not at.exception and shown(at) == (n, 5)
    at.button(key="dp-reset").click().run()
    assert not at.exception and shown(at) == (0, 0) and not at.slider


def test_play_advances_one_sweep_per_tick_and_pause_stops(open_page):
    at = open_page(PAGE)
    at.button(key="dp-play-btn").click().run()
    assert shown(at) == (1, 1) and at.session_state["dp-play"]
    at.run()  # one run_every tick
    at.run()
    assert shown(at) == (3, 3) and at.slider(key="dp-k").disabled
    at.button(key="dp-play-btn").click().run()
    assert not at.session_state["dp-play"] and shown(at) == (3, 3)
    at.run()
    assert shown(at) == (3, 3) and not at.exception


def test_a_stored_learner_beside_the_sweeps(db, open_page, slippery_mdp):
    config = TrainConfig(env="CliffWalkingSlippery-v1", algo="soft", beta=10.0, episodes=40, seeds=2, max_steps=300)
    store = open_store(db)
    train_and_save(config, store, "soft-run")
    q = store.load_state("soft-run").q
    at = open_page(PAGE)
    at.selectbox(key="dp-run").set_value("soft-run").run()
    assert not at.exception and not at.error
    at.selectbox(key="dp-seed").set_value(1).run()
    at.button(key="dp-jump").click().run()
    assert not at.exception
    specs = charts(at)
    assert len(specs) == 7  # three grids, the learner, its gap per sweep and per episode, the convergence curve
    v_learner = np.where(slippery_mdp.terminal, 0.0, logsumexp(q[1]) / 10.0)  # seed 1 is the second
    drawn = grid_values(specs[4])  # after the three grids and the convergence curve
    live = ~slippery_mdp.grid.unreachable & ~slippery_mdp.terminal
    np.testing.assert_allclose(drawn[live], v_learner[live], rtol=1e-12)
    gap = {t["name"]: array(t["y"]) for t in specs[5]["data"]}
    soft = solve(slippery_mdp, "soft", beta=10.0, gamma=0.95)
    final = gap["soft VI (variational)"][soft.iterations]
    assert final == pytest.approx(np.max(np.abs(v_learner[live] - soft.v[live] / 10.0)), rel=1e-9)
    assert gap["soft VI (variational)"][0] == pytest.approx(np.max(np.abs(v_learner[live])), rel=1e-9)
    text = " ".join(c.value for c in at.caption)
    assert "keeps each seed's latest Q-table (after episode 40)" in text
    n = at.session_state["dp-n"]
    assert f"At sweep {n} (a method that converged sooner: its last), max_s |V_learner − V_k|" in text
    assert (
        f"soft VI (variational) {final:.3g}" in text
        and f"hard (value iteration) {gap['hard (value iteration)'][-1]:.3g}" in text
    )
    assert "It was trained corrected, and the solvers are solved the same way." in text
    assert "solved like the learner, corrected (textbook: V = 0 at terminal cells" in text
    assert "Against the solvers as printed (the study's appendix code" in text  # the other convention beside it


def test_a_learner_in_an_edited_world_is_solved_in_that_world(db, open_page):
    """A goal dropped in the middle of the cliff's top row: the solvers solve the run's world."""
    edits = (CellEdit(state=5, kind="goal"),)
    config = TrainConfig(env="CliffWalking-v1", algo="q", episodes=20, max_steps=200, edits=edits)
    train_and_save(config, open_store(db), "edited")
    mdp = build_mdp(config)
    at = open_page(PAGE)
    at.selectbox(key="dp-run").set_value("edited").run()
    at.button(key="dp-jump").click().run()
    box = at.selectbox(key="dp-env-learner")  # the World box names the learner's world, not the default
    assert not at.exception and box.disabled and box.value == "CliffWalking-v1 (edited)"
    hard = grid_values(charts(at)[0])
    sol = solve(mdp, "hard", beta=10.0, gamma=0.95)
    np.testing.assert_allclose(hard, np.where(mdp.grid.unreachable, np.nan, sol.v), rtol=1e-12, atol=1e-12)
    assert hard[4] == pytest.approx(-1.0)  # one step from the new goal


def test_a_backup_that_never_settles_is_shown_as_such(open_page):
    at = open_page(PAGE)
    at.selectbox(key="dp-env").set_value("CliffWalking-v1")
    at.number_input(key="dp-beta").set_value(1.0)
    at.number_input(key="dp-gamma").set_value(1.0).run()
    assert not at.exception and not at.error
    assert "soft VI (variational), exact posterior: still moving after 5,000 sweeps at γ = 1" in at.warning[0].value
    at.button(key="dp-jump").click().run()
    assert shown(at) == (5000, 5000) and not at.exception
    assert sum("not converged in 5000 sweeps" in c.value for c in at.caption) == 2


def reference_v(q: np.ndarray, beta: float, terminal: np.ndarray) -> np.ndarray:
    """Soft V in reward units, log Σ_a exp Q / β, written out with numpy (max-shifted)."""
    top = q.max(axis=1)
    return np.where(terminal, 0.0, (top + np.log(np.exp(q - top[:, None]).sum(axis=1))) / beta)


def test_the_learner_after_episode_k_of_its_history(db, open_page, slippery_mdp):
    config = TrainConfig(env="CliffWalkingSlippery-v1", algo="soft", beta=10.0, episodes=300, seeds=2, max_steps=300)
    store = open_store(db)
    train_and_save(config, store, "history")
    episodes, q_hist = store.q_history("history")
    assert episodes.tolist() == [50, 100, 150, 200, 250, 300]
    at = open_page(PAGE)
    at.selectbox(key="dp-run").set_value("history").run()
    slider = at.select_slider(key="dp-episode")
    assert not at.exception and slider.options == [str(e) for e in episodes] and slider.value == 300
    assert not at.selectbox(key="dp-seed").disabled

    at.select_slider(key="dp-episode").set_value(50).run()
    assert not at.exception and not at.error and at.selectbox(key="dp-seed").disabled
    specs = charts(at)
    assert len(specs) == 7
    live = ~slippery_mdp.grid.unreachable & ~slippery_mdp.terminal
    v_50 = reference_v(q_hist[0], 10.0, slippery_mdp.terminal)
    learner = specs[4]  # after the three grids and the convergence curve
    np.testing.assert_allclose(grid_values(learner)[live], v_50[live], rtol=1e-12)
    assert "after episode 50 · mean Q over seeds" in learner["layout"]["title"]["text"]
    assert learner["data"][0]["zmin"] == specs[1]["data"][0]["zmin"]  # soft VI's colour scale
    assert learner["data"][0]["zmax"] == specs[1]["data"][0]["zmax"]
    sweep_gap = {t["name"]: array(t["y"]) for t in specs[5]["data"]}
    assert sweep_gap["soft VI (variational)"][0] == pytest.approx(np.max(np.abs(v_50[live])), rel=1e-9)

    approach = {t["name"]: (array(t["x"]), array(t["y"])) for t in specs[6]["data"]}
    soft = solve(slippery_mdp, "soft", beta=10.0, gamma=0.95)
    x, y = approach["soft VI (variational)"]
    assert x.tolist() == episodes.tolist()
    expected = [np.max(np.abs(reference_v(q, 10.0, slippery_mdp.terminal)[live] - soft.v[live] / 10.0)) for q in q_hist]
    np.testing.assert_allclose(y, expected, rtol=1e-9, atol=1e-9)
    assert y[-1] < y[0]  # the soft learner approaches soft VI's fixed point
    assert specs[6]["layout"]["shapes"][0]["x0"] == 50

    at.button(key="dp-jump").click().run()
    at.select_slider(key="dp-episode").set_value(200).run()
    assert not at.exception and at.select_slider(key="dp-episode").value == 200
    v_200 = reference_v(q_hist[3], 10.0, slippery_mdp.terminal)
    np.testing.assert_allclose(grid_values(charts(at)[4])[live], v_200[live], rtol=1e-12)


@pytest.mark.parametrize(
    ("key", "value", "words"), [("dp-beta", 1e6, "β must be a number in"), ("dp-gamma", 1.5, "γ must be")]
)
def test_a_value_outside_its_range_is_refused_in_one_line_not_replaced(open_page, key: str, value: float, words: str):
    """The fields have no widget bounds (which would silently hand the page the previous value)."""
    at = open_page(PAGE)
    at.number_input(key=key).set_value(value).run()
    assert not at.exception and len(at.error) == 1 and words in at.error[0].value
    assert at.number_input(key=key).value == value  # what the user typed is what was refused


def arrows(spec: dict, cols: int) -> dict[int, list[int]]:
    """The actions drawn from each state: one arrow head per (state, action), read back from its
    marker's state (customdata) and where it points from the cell's centre."""
    vectors = {(-1, 0): 0, (0, 1): 1, (1, 0): 2, (0, -1): 3}  # CliffWalking: up, right, down, left
    drawn: dict[int, list[int]] = {}
    for t in spec["data"]:
        if t["type"] != "scatter" or t.get("marker", {}).get("symbol") != "arrow":
            continue
        for x, y, (s, _) in zip(array(t["x"]), array(t["y"]), array(t["customdata"]).reshape(-1, 2)):
            r0, c0 = divmod(int(s), cols)
            drawn.setdefault(int(s), []).append(
                vectors[(int(np.sign(round(y - r0, 9))), int(np.sign(round(x - c0, 9))))]
            )
    return drawn


def test_an_as_printed_learner_is_measured_against_the_solvers_as_printed_and_both_gaps_are_shown(
    db, open_page, cliff_mdp
):
    """The study's code bootstraps V(goal) = log|A|: against the corrected soft VI this learner sits
    0.13 away for that reason alone; against soft VI as printed it has converged."""
    config = TrainConfig(env="CliffWalking-v1", algo="soft", beta=10.0, episodes=3000, seeds=2, as_printed=True)
    store = open_store(db)
    train_and_save(config, store, "printed")
    q_mean = store.load_state("printed").q.mean(axis=0)
    at = open_page(PAGE)
    assert at.selectbox(key="dp-run").options == ["none", "Soft Q-learning (as printed) on CliffWalking-v1 · printed"]
    at.selectbox(key="dp-run").set_value("printed").run()
    at.button(key="dp-jump").click().run()
    assert not at.exception and not at.error
    assert "trained as printed" in at.info[0].value and "V = log|A| at terminal cells" in at.info[0].value
    specs = charts(at)
    live = ~cliff_mdp.grid.unreachable & ~cliff_mdp.terminal
    goal = int(np.flatnonzero(cliff_mdp.terminal)[0])
    printed = {m: solve(cliff_mdp, m, beta=10.0, gamma=0.95, as_printed=True) for m in METHODS}
    corrected = solve(cliff_mdp, "soft", beta=10.0, gamma=0.95)
    soft_grid = grid_values(specs[1])
    np.testing.assert_allclose(soft_grid[live], printed["soft"].v[live] / 10.0, rtol=1e-12)
    assert soft_grid[goal] == pytest.approx(np.log(4) / 10.0)  # the grids are solved as printed
    assert "as printed" in specs[1]["layout"]["title"]["text"]

    # the learner in its own convention: V(goal) is what it bootstraps from, log Σ exp 0 / β
    v_learner = (q_mean.max(axis=1) + np.log(np.exp(q_mean - q_mean.max(axis=1)[:, None]).sum(axis=1))) / 10.0
    assert grid_values(specs[4])[goal] == pytest.approx(np.log(4) / 10.0)
    own = np.max(np.abs(v_learner[live] - printed["soft"].v[live] / 10.0))
    other = np.max(np.abs(v_learner[live] - corrected.v[live] / 10.0))
    assert own < 1e-6 and other > 0.1  # the whole gap to the corrected soft VI is the convention's
    approach = {t["name"]: array(t["y"]) for t in specs[6]["data"]}
    assert approach["soft VI (variational)"][-1] == pytest.approx(own, abs=1e-9)
    text = " ".join(c.value for c in at.caption)
    assert "It was trained as printed, and the solvers are solved the same way." in text
    assert "solved like the learner, as printed" in text and f"soft VI (variational) {own:.3g}" in text
    assert "Against the solvers corrected (textbook: V = 0 at terminal cells, greedy ties split evenly) instead" in text
    assert f"soft VI (variational) {other:.3g}" in text


def test_an_as_printed_q_learner_draws_its_greedy_arrows_to_the_first_maximising_action(db, open_page, cliff_mdp):
    """A short run leaves states whose Q ties (all 0, never visited): np.argmax's first index is drawn,
    one arrow, as the run's Q-table CSV has it, not the ties split."""
    config = TrainConfig(env="CliffWalking-v1", algo="q", episodes=30, seeds=1, as_printed=True)
    store = open_store(db)
    train_and_save(config, store, "printed-q")
    q = store.load_state("printed-q").q[0]
    at = open_page(PAGE)
    at.selectbox(key="dp-run").set_value("printed-q").run()
    assert not at.exception and not at.error
    drawn = arrows(charts(at)[4], cliff_mdp.grid.shape[1])
    geom = cliff_mdp.grid
    acting = [s for s in range(48) if s not in geom.goals + geom.hazards and not geom.unreachable[s]]
    tied = [s for s in acting if np.sum(q[s] == q[s].max()) > 1]
    assert len(tied) > 5  # the rule matters here
    assert drawn == {s: [int(np.argmax(q[s]))] for s in acting}
    assert "its greedy arrows, like value iteration's, go to the first maximising action" in " ".join(
        c.value for c in at.caption
    )
