"""The study's pages run headless (AppTest), draw their figures, and caption numbers they measured."""

from __future__ import annotations

import base64
import json
import math
import re
from types import SimpleNamespace

import numpy as np
import pytest

from rlinf.core.config import ConfigError, parse_betas
from rlinf.core.exact import evaluate, solve
from rlinf.core.mdp import compile_env
from rlinf.core.numbers import fmt
from rlinf.study.closing import sweep_closing
from rlinf.study.inference import compare
from tests.dashboard.test_pages_multigoal import unescaped


def test_theory_page_plots_the_exact_curves_and_explains_beta_1(open_page, captions):
    at = open_page("pages/theory.py")
    assert len(at.get("plotly_chart")) == 4
    assert len(at.get("latex")) >= 6  # Table 3.1, both columns
    text = captions(at)
    assert f"log 4 = {math.log(4):.3f}" in text and f"{math.log(4) - 1:+.3f}" in text
    mdp = compile_env("CliffWalking-v1")
    length = evaluate(mdp, solve(mdp, "soft", beta=1.0, gamma=0.95).pi).expected_length
    assert f"{length:,.1f} steps" in text  # measured on the page, not typed in
    assert "A heuristic." in text and "It is only a heuristic" in text
    # Table 3.1 as printed has Q = r + E[V'] in both columns: the page says it wrote γ and β in
    assert "no discount γ and no β" in text and "writes γ into both and β·r into the soft column" in text
    length_fig = at.get("plotly_chart")[0].proto.spec
    assert "V(goal) = 0" in length_fig and "V(goal) = log 4 (study's code)" in length_fig
    assert '"type":"log"' in length_fig.replace(" ", "")
    assert "with V(goal) = 0 the soft-optimal policy ends with probability 1" in text
    assert "with V(goal) = log 4 the soft-optimal policy ends with probability 1" in text
    # the section opens with its answer, from the exact lengths computed here
    hard = evaluate(mdp, solve(mdp, "hard", beta=1.0, gamma=0.95).pi).expected_length
    answers = [unescaped(h.value) for h in at.subheader if h.value.startswith("At β")]
    assert answers == [
        f"At β = 1 the soft-optimal policy wanders: its episode lasts {fmt(length)} steps on average, against the "
        f"shortest path's {fmt(hard)}; a uniformly random step earns log 4 = {math.log(4):.3f} nats of entropy "
        "for a cost of 1.000."
    ]
    for element in [*at.caption, *at.subheader, *at.markdown]:
        assert len(unescaped(element.value).split()) <= 80, element.value  # no paragraph over 80 words
    at.select_slider(key="theory-beta").set_value(10.0)
    at.run()
    assert not at.exception
    length = evaluate(mdp, solve(mdp, "soft", beta=10.0, gamma=0.95).pi).expected_length
    assert f"At β = 10 the soft-optimal policy's episode lasts {length:,.1f} steps" in captions(at)
    assert [h.value for h in at.subheader if "walks almost straight to the goal" in h.value]


def test_inference_page_shows_three_policies_per_world_and_the_posteriors_optimism(open_page, captions):
    at = open_page("pages/inference.py")
    assert len(at.get("plotly_chart")) == 6
    slippery = {
        r.method: r
        for r in compare(compile_env("CliffWalkingSlippery-v1"), beta=10.0, gamma=0.95, n_rollouts=300, max_steps=500)
    }
    text = unescaped(captions(at))
    post, soft = slippery["posterior"], slippery["soft"]
    assert f"posterior promises V(start) = {fmt(post.v_start_reward, '.2f')}, higher than soft's" in text
    assert fmt(post.evaluation.expected_return) in text and "worse than soft's" in text
    assert f"{post.rollouts.success_rate:.0%} of the posterior's" in text
    assert (
        f"achieves a soft value of {fmt(post.policy_soft_value_reward)}, against soft's "
        f"{fmt(soft.policy_soft_value_reward)}" in text
    )
    # whole clauses (it once read "the posterior it falls 212.14 short")
    assert f"soft promised {fmt(soft.v_start_reward, '.2f')} and delivers it" in text
    gap = fmt(post.v_start_reward - post.policy_soft_value_reward, ".2f")
    assert f"the posterior promised {fmt(post.v_start_reward, '.2f')} and falls {gap} short" in text
    assert "it falls" not in text
    assert "γ sits inside the exponent" in text
    # the answer first, in one sentence, said from the same numbers
    answer = unescaped(at.subheader[0].value)
    assert answer == (
        f"On the slippery cliff exact inference is optimistic (β = 10): the posterior promises V(start) = "
        f"{fmt(post.v_start_reward, '.2f')} and its policy achieves {fmt(post.policy_soft_value_reward)}; "
        f"the variational (soft) policy promised {fmt(soft.v_start_reward, '.2f')} and delivers it."
    )
    for element in [*at.caption, *at.subheader]:
        assert len(unescaped(element.value).split()) <= 80, element.value  # no paragraph over 80 words


def run_sweep(at, betas: str, seeds: int) -> None:
    """A short sweep (20 episodes, 300-step cap) trained by the page's button."""
    at.text_input(key="sweep-betas").set_value(betas)
    at.number_input(key="sweep-seeds").set_value(seeds)
    at.number_input(key="sweep-episodes").set_value(20)
    at.number_input(key="sweep-max-steps").set_value(300)
    at.button(key="sweep-run").click()
    at.run()
    assert not at.exception and not at.error


def test_sweep_page_trains_on_click_and_keeps_the_result(open_page, captions):
    at = open_page("pages/beta_sweep.py")
    assert not at.get("plotly_chart")
    run_sweep(at, "1,10", seeds=2)
    assert len(at.get("plotly_chart")) == 3
    _, result = at.session_state["beta-sweep-result"]
    hard = result.hard_summary("return")[0]
    assert f"Q-learning's final return: {fmt(hard)}" in captions(at)
    assert at.get("download_button")
    at.run()  # a rerun shows the kept result without training again
    assert len(at.get("plotly_chart")) == 3 and at.session_state["beta-sweep-result"][1] is result


def reach_from(betas: np.ndarray, soft: np.ndarray, hard: float, tol: float) -> float | None:
    """The smallest β from which on (every larger grid β too) soft >= hard − tol·|hard|, by a loop."""
    order = np.argsort(betas)
    for k in range(len(order)):
        if all(soft[i] >= hard - tol * abs(hard) for i in order[k:]):
            return float(betas[order[k]])
    return None


@pytest.mark.parametrize("betas", ["0.05,0.1", "1,10,50"])
def test_the_sweep_caption_claims_the_reduction_only_when_it_was_measured(open_page, captions, betas):
    at = open_page("pages/beta_sweep.py")
    run_sweep(at, betas, seeds=2)
    _, r = at.session_state["beta-sweep-result"]
    reach = reach_from(r.betas, r.summary("return")[0], r.hard_summary("return")[0], 0.1)
    exact = reach_from(r.betas, r.exact["return"], r.exact_hard["return"], 0.01)
    text = " ".join(unescaped(c.value) for c in at.caption)
    assert ("Reducing to hard optimality by scaling the rewards, as a curve" in text) == (reach is not None)
    if reach is None:
        assert "no β brought trained soft Q within 10% of Q-learning's final return" in text
        assert ("the exact soft policy does reach" in text) == (exact is not None)
    else:
        assert f"from β = {reach:g} on, trained soft Q is within 10% of Q-learning" in text
    # the result opens with its answer in one sentence, said from the same two measurements
    answer = unescaped(at.subheader[0].value)
    trained = f"from β = {reach:g} on" if reach is not None else "never comes within 10% of Q-learning's"
    exact_says = f"hard optimum (within 1%) from β = {exact:g} on" if exact is not None else "never comes within 1%"
    assert answer.startswith("Trained soft Q") and trained in answer and exact_says in answer, answer
    for element in [*at.caption, *at.subheader]:
        assert len(unescaped(element.value).split()) <= 80, element.value  # no paragraph over 80 words


def test_the_closing_sentence_says_what_was_measured_when_no_beta_reaches():
    assert sweep_closing(None, None) == (
        "On this grid no β brought trained soft Q within 10% of Q-learning's final return; nor does the exact soft "
        "policy come within 1% of the hard optimum, so this curve shows the gap, not the reduction to hard "
        "optimality: widen β or train longer."
    )
    assert "the exact soft policy does reach the hard optimum within 1% from β = 20 on" in sweep_closing(None, 20.0)
    assert sweep_closing(5.0, 20.0).startswith("Reducing to hard optimality by scaling the rewards, as a curve")


def test_a_one_seed_sweep_shows_no_interval(open_page, captions):
    at = open_page("pages/beta_sweep.py")
    run_sweep(at, "10,1", seeds=1)
    measured = next(unescaped(c.value) for c in at.caption if c.value.startswith("Measured on"))
    assert "one seed: no interval." in measured and "[" not in measured  # no [x, x] posing as a CI
    names = {t.get("name") for c in at.get("plotly_chart") for t in json.loads(c.proto.spec)["data"]}
    assert "soft Q (trained, one seed: no band)" in names


def test_sweep_page_reports_bad_betas_in_one_line(open_page):
    at = open_page("pages/beta_sweep.py")
    at.text_input(key="sweep-betas").set_value("1,zero")
    at.button(key="sweep-run").click()
    at.run()
    assert not at.exception
    with pytest.raises(ConfigError) as refused:
        parse_betas("1,zero", "β")
    assert [re.sub(r"\\(.)", r"\1", e.value) for e in at.error] == [str(refused.value)]  # shown escaped (ui.text.plain)


def fast_sweep(at) -> None:
    """Settings that train in about a second."""
    at.text_input(key="sweep-betas").set_value("1,10")
    at.number_input(key="sweep-seeds").set_value(4)
    at.number_input(key="sweep-episodes").set_value(20)
    at.number_input(key="sweep-max-steps").set_value(300)


def test_sweep_page_refuses_out_of_range_numbers_in_one_line(open_page):
    at = open_page("pages/beta_sweep.py")
    for key, value, message in (
        ("sweep-seeds", 5000, "seeds must be a whole number in 1..1,000, got 5000"),
        ("sweep-seeds", 2.5, "seeds must be a whole number in 1..1,000, got 2.5"),
        ("sweep-episodes", -5, "episodes must be a whole number in 1..1,000,000, got -5"),
        ("sweep-gamma", 2, "γ must be a number in [0, 1], got 2"),
    ):
        at.number_input(key=key).set_value(value)
        at.run()
        assert not at.exception
        assert [e.value for e in at.error] == [message.replace("[", "\\[").replace("]", "\\]")]
        assert at.number_input(key=key).value == value  # the typed value stays, it is not replaced
        assert at.button(key="sweep-run").disabled
        at.number_input(key=key).set_value({"sweep-seeds": 3, "sweep-episodes": 1000, "sweep-gamma": 0.95}[key])
    at.run()
    assert not at.error and not at.button(key="sweep-run").disabled


def test_sweep_settings_and_result_survive_a_page_change(open_page):
    at = open_page("pages/beta_sweep.py")
    fast_sweep(at)
    at.button(key="sweep-run").click()
    at.run()
    assert not at.exception and not at.error
    result = at.session_state["beta-sweep-result"][1]
    assert result.base.seeds == 4
    at.switch_page("app.py").run()
    at.switch_page("pages/beta_sweep.py").run()
    assert not at.exception
    assert at.number_input(key="sweep-seeds").value == 4 and at.text_input(key="sweep-betas").value == "1,10"
    assert not at.info and not at.warning  # no false "settings have changed", nothing cancelled
    assert len(at.get("plotly_chart")) == 3 and at.session_state["beta-sweep-result"][1] is result
    at.number_input(key="sweep-seeds").set_value(3).run()
    assert [i.value for i in at.info] == [
        "Showing the last sweep run; the settings above have changed since — press Run to train them."
    ]


def test_a_sweep_stopped_before_it_finished_is_reported_as_cancelled(open_page):
    at = open_page("pages/beta_sweep.py")
    # What a sweep leaves when Streamlit stops its script mid-training (the user left or edited a field):
    at.session_state["beta-sweep-running"] = SimpleNamespace(betas="0.1,1,10", env="CliffWalking-v1")
    at.run()
    assert [w.value for w in at.warning] == [
        (
            "The sweep over β = 0.1,1,10 on CliffWalking-v1 was cancelled before it finished: leaving this page or "
            "changing a setting while it trains stops it. Press Run the sweep to train it again."
        )
    ]
    at.run()
    assert not at.warning  # said once


def test_a_one_beta_sweep_draws_its_reference_levels(open_page):
    at = open_page("pages/beta_sweep.py")
    fast_sweep(at)
    at.text_input(key="sweep-betas").set_value("3")
    at.button(key="sweep-run").click()
    at.run()
    assert not at.exception and not at.error
    _, result = at.session_state["beta-sweep-result"]
    spec = json.loads(at.get("plotly_chart")[0].proto.spec)
    levels = {t["name"]: t for t in spec["data"] if t["name"] in ("Q-learning (trained)", "hard-optimal (exact)")}
    assert set(levels) == {"Q-learning (trained)", "hard-optimal (exact)"}
    for trace in levels.values():
        lo, hi = decoded(trace["x"])
        assert lo < 3 < hi and math.isclose(math.log(3 / lo), math.log(hi / 3))  # centred on the log axis
    hard = result.hard_summary("return")[0]  # negative: the log axis draws −return
    assert decoded(levels["Q-learning (trained)"]["y"]).tolist() == [-hard, -hard]


def decoded(values) -> np.ndarray:
    """A plotly JSON array: a list, or typed binary data."""
    if isinstance(values, dict):
        return np.frombuffer(base64.b64decode(values["bdata"]), dtype=values["dtype"])
    return np.asarray(values, dtype=np.float64)


def test_inference_page_refuses_out_of_range_numbers_and_keeps_its_settings(open_page):
    at = open_page("pages/inference.py")
    at.number_input(key="inf-n").set_value(100000).run()
    assert not at.exception
    assert [e.value for e in at.error] == ["rollouts per policy must be a whole number in 10..5,000, got 100000"]
    assert not at.get("plotly_chart")
    at.number_input(key="inf-n").set_value(50)
    at.select_slider(key="inf-beta").set_value(3.0).run()
    assert not at.error and len(at.get("plotly_chart")) == 6
    at.switch_page("pages/theory.py").run()
    at.select_slider(key="theory-gamma").set_value(0.99).run()
    at.switch_page("pages/inference.py").run()
    assert at.number_input(key="inf-n").value == 50 and at.select_slider(key="inf-beta").value == 3.0
    at.switch_page("pages/theory.py").run()
    assert not at.exception and at.select_slider(key="theory-gamma").value == 0.99
