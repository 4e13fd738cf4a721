"""The fine-tuning result in plain words: the headline, the student table, the threshold's say,
each checked against numbers computed here."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest
from scipy import stats

from rlinf.core.envs import GOAL_NAMES
from rlinf.study.finetune import pretrain_finetune
from rlinf.study.finetune_verdict import ArmRuns, LearnerVerdict, learner_verdict
from rlinf.study.finetune_words import LEGEND, at_threshold, by_threshold, headline, student_table
from rlinf.study.multigoal import MultiGoalConfig
from rlinf.study.replication import seed_blocks
from tests.study.test_finetune import SMALL, reference_hold, synthetic_run


def planted(hard: list[float], soft: list[float], scratch: float = 50.0) -> ArmRuns:
    rows = lambda x: np.tile(np.asarray(x, dtype=float), (4, 1))
    return ArmRuns(
        {"scratch": rows([scratch] * len(hard)), "hard-pretrained": rows(hard), "soft-pretrained": rows(soft)},
        {},
        301.0,
    )


@dataclass
class Judged:
    """The two things headline() reads of a FinetuneResult: its verdicts and its config."""

    learners: dict[str, LearnerVerdict]
    config: MultiGoalConfig

    def verdicts(self) -> dict[str, LearnerVerdict]:
        return self.learners


def power_two_blocks(n: int, tests: int) -> float:
    """P(both blocks of n are significant the right way at 0.05/tests | 80/20), from scipy."""
    per = sum(
        stats.binom.pmf(k, n, 0.8) for k in range(n + 1) if k > n - k and stats.binomtest(k, n).pvalue < 0.05 / tests
    )
    return per**2


def test_an_underpowered_null_reads_no_difference_found_with_its_power():
    mixed = [30.0, 10, 30, 10, 30, 10, 30, 10] * 2, [10.0, 30, 10, 30, 10, 30, 10, 30] * 2  # 4 vs 4 per block
    blocks = seed_blocks(0, 8, 2)
    v = {lr: learner_verdict(lr, planted(*mixed), blocks, None) for lr in ("q", "soft")}
    for lv in v.values():
        assert lv.word == "not-detected" and lv.verdict.power == pytest.approx(power_two_blocks(8, 3))
    text = headline(Judged(v, MultiGoalConfig()))
    assert text.startswith(
        f"No difference found between soft- and hard-pretrained agents (power {power_two_blocks(8, 3):.0%})"
    )
    assert len(text.split()) <= 80
    slow = {lr: learner_verdict(lr, planted(*mixed, scratch=1.0), blocks, None) for lr in ("q", "soft")}
    assert (
        headline(Judged(slow, MultiGoalConfig())).count("both pretrainings are slower than learning from scratch") == 1
    )


def test_the_student_table_says_each_answer_in_words_and_the_legend_spells_out_every_code():
    blocks = seed_blocks(0, 8, 2)
    v = {lr: learner_verdict(lr, planted([30.0] * 16, [10.0] * 16), blocks, None) for lr in ("q", "soft")}
    rows = student_table(Judged(v, MultiGoalConfig()))
    assert len(rows["answer"]) == 6 and rows["answer"][0] == "yes: soft pretraining is faster in every seed block"
    assert all("-" not in a.split(":")[0] for a in rows["answer"])  # no verdict code in an answer
    assert {"robust-…", "leans-…", "no-difference", "not-detected", "inconclusive", "too-few", "power"} <= set(LEGEND)


def test_a_threshold_rereads_the_same_curves():
    rng = np.random.default_rng(0)
    curves = np.cumsum(rng.uniform(0, 2, size=(5, 40)), axis=1) - 60.0  # rising towards 0, optimum −10
    run = synthetic_run(curves, optimum=-10.0, threshold=0.9, hold=3)
    for t in (0.7, 0.8, 0.9):
        moved = at_threshold(_Result({"north": run}), t).runs["north"]
        want = [reference_hold(list(c), -10.0 - (1 - t) * 10.0, 3) for c in curves]
        np.testing.assert_array_equal(moved.episodes_to_hold("scratch/q"), want)


@dataclass(frozen=True)
class _Result:
    """The two FinetuneResult fields at_threshold replaces."""

    runs: dict
    config: MultiGoalConfig = MultiGoalConfig()


@pytest.fixture(scope="module")
def all_goals():
    return pretrain_finetune(SMALL, goals=GOAL_NAMES)


def test_by_threshold_flags_a_word_that_moves(all_goals):
    rows = by_threshold(all_goals)
    for i in range(len(rows["question"])):
        words = {rows[f"at {t}"][i] for t in (0.7, 0.8, 0.9)}
        assert rows["depends on the threshold"][i] == ("yes" if len(words) > 1 else "no")
    judged = at_threshold(all_goals, 0.7).verdicts()
    assert rows["at 0.7"][0] == judged["q"].word and rows["at 0.7"][3] == judged["soft"].word
