"""The fine-tuning result in words a student knows: one headline, a small table, the threshold's say.

Pure functions of a FinetuneResult (rlinf.study.finetune): the page only lays them out. The words
follow the verdict's rules (rlinf.study.replication): "no difference found" while the test's power
is below 80% (it could not have seen a real difference), "no difference" only with that power,
"leans" when every seed block points the same way but not all are significant.
"""

from __future__ import annotations

from dataclasses import replace
from typing import Any

from rlinf.study.finetune_verdict import LearnerVerdict
from rlinf.study.replication import POWER_NEEDED

FinetuneResult = Any
"""rlinf.study.finetune.FinetuneResult (not imported: finetune imports this module for its JSON)."""

THRESHOLDS = (0.7, 0.8, 0.9)
"""The thresholds the verdict is shown at, side by side (a word that changes between them hangs on it)."""
POWERED_SEEDS = 36
"""Seeds per block at which two blocks reach 80% power after Holm over 4 tests (83%; K = 8 gives 3%)."""
POWERED_SECONDS = 62
"""Measured: ``rlinf finetune --seeds 36 --replicates 2 --goal all`` at --size 9 on the shared 2-core machine."""
LEARNER_WORDS = {"q": "Q-learning", "soft": "soft Q-learning"}
"""How a student names each fine-tuning learner."""
QUESTIONS = {
    "pretraining": "Is soft pretraining faster to fine-tune than hard pretraining?",
    "hard_pretrained": "Is hard pretraining faster than learning from scratch?",
    "soft_pretrained": "Is soft pretraining faster than learning from scratch?",
}
"""Each test of a learner, as the question it answers."""
LEGEND = {
    "robust-…": "every seed block finds the same difference (significant after Holm's correction)",
    "leans-…": "every seed block points the same way, but not every block is significant",
    "no-difference": "no block finds a difference, and the test had at least 80% power to find an 80/20 split",
    "not-detected": "no block finds a difference, but the power was under 80%: a real difference could be missed",
    "inconclusive": "the seed blocks (or the two tie rules) disagree",
    "too-few": "too few agents with a difference to test",
    "power": "chance that every block calls a true 80/20 split (80% of agents faster one way)",
}
"""Every code the table uses, spelled out."""


def power_note(result: FinetuneResult) -> str:
    """The power this run had, and the setting that would have 80%."""
    power = min(v.verdict.power for v in result.verdicts().values())
    block = result.config.seeds // result.replicates
    return (
        f"This run: {block} seeds a block × {result.replicates} blocks, power {power:.0%} to see an 80/20 split. "
        f"Powered setting: {POWERED_SEEDS} seeds a block × 2 blocks (83% after Holm's correction; "
        f"{POWERED_SECONDS} s for all four goals on the 9×9 world on this 2-core machine)."
    )


def plain_word(word: str, power: float, faster: str, slower: str) -> str:
    """A verdict word as a short phrase: ``faster``/``slower`` name the test's two directions."""
    phrases = {
        "robust-soft-faster": f"yes: {faster} is faster in every seed block",
        "robust-hard-faster": f"no: {slower} is faster in every seed block",
        "robust-pretrained-faster": f"yes: {faster} is faster in every seed block",
        "robust-scratch-faster": f"no: {slower} is faster in every seed block",
        "leans-soft-faster": f"leans yes: {faster} is ahead in every block, not significantly in all",
        "leans-hard-faster": f"leans no: {slower} is ahead in every block, not significantly in all",
        "leans-pretrained-faster": f"leans yes: {faster} is ahead in every block, not significantly in all",
        "leans-scratch-faster": f"leans no: {slower} is ahead in every block, not significantly in all",
        "no-difference": "no difference (the test could have seen one)",
        "not-detected": f"no difference found, but the test could easily miss one (power {power:.0%})",
        "inconclusive": "unclear: the seed blocks or the tie rules disagree",
        "too-few": "too few agents to tell",
    }
    return phrases[word]


def tests_of(v: LearnerVerdict) -> dict[str, tuple[str, float, str, str]]:
    """question key -> (word, power, name of the faster arm if yes, name if no) of one learner."""
    out = {"pretraining": (v.word, v.verdict.power, "soft pretraining", "hard pretraining")}
    for arm, test in v.vs_scratch.items():
        out[arm] = (test.word, test.power, arm.replace("_", " ").replace("pretrained", "pretraining"), "scratch")
    return out


def student_table(result: FinetuneResult) -> dict[str, list]:
    """One row per (learner, question): the answer in words, the agents' count and the power."""
    rows: dict[str, list] = {"fine-tuned by": [], "question": [], "answer": [], "power": []}
    for learner, v in result.verdicts().items():
        for key, (word, power, yes, no) in tests_of(v).items():
            rows["fine-tuned by"].append(LEARNER_WORDS[learner])
            rows["question"].append(QUESTIONS[key])
            rows["answer"].append(plain_word(word, power, yes, no))
            rows["power"].append(f"{power:.0%}")
    return rows


def headline(result: FinetuneResult) -> str:
    """One plain sentence answering the page's question (is soft pretraining easier to fine-tune?)."""
    verdicts = result.verdicts()
    words = {v.word for v in verdicts.values()}
    power = min(v.verdict.power for v in verdicts.values())
    if words == {"robust-soft-faster"}:
        first = "Soft-pretrained agents fine-tune faster than hard-pretrained ones with both learners"
    elif words == {"robust-hard-faster"}:
        first = "Hard-pretrained agents fine-tune faster than soft-pretrained ones with both learners"
    elif words <= {"no-difference", "not-detected"}:
        seen = "found" if power < POWER_NEEDED else "(the test could have seen one)"
        first = f"No difference {seen} between soft- and hard-pretrained agents (power {power:.0%})"
    else:
        parts = [
            f"{LEARNER_WORDS[lr]}: {plain_word(v.word, v.verdict.power, 'soft', 'hard')}" for lr, v in verdicts.items()
        ]
        first = "Soft vs hard pretraining — " + "; ".join(parts)
    slower = {
        lr: [arm.split("_")[0] for arm, t in v.vs_scratch.items() if t.word == "robust-scratch-faster"]
        for lr, v in verdicts.items()
    }
    if all(len(arms) == 2 for arms in slower.values()):
        rest = "; both pretrainings are slower than learning from scratch"
    else:
        said = [f"with {LEARNER_WORDS[lr]} {' and '.join(arms)} pretraining" for lr, arms in slower.items() if arms]
        rest = f"; slower than learning from scratch: {', '.join(said)}" if said else ""
    return f"{first}{rest} ({result.config.size}×{result.config.size} world, threshold {result.config.threshold:g})."


def at_threshold(result: FinetuneResult, threshold: float) -> FinetuneResult:
    """The same runs judged at another threshold: episodes-to-hold are re-read from the exact
    curves, nothing is retrained."""
    runs = {g: replace(r, threshold=threshold) for g, r in result.runs.items()}
    return replace(result, runs=runs, config=replace(result.config, threshold=threshold))


def by_threshold(result: FinetuneResult, thresholds: tuple[float, ...] = THRESHOLDS) -> dict[str, list]:
    """A table: one row per (learner, question), the word at each threshold, and whether it hangs on it."""
    judged = {t: at_threshold(result, t).verdicts() for t in thresholds}
    rows: dict[str, list] = {"fine-tuned by": [], "question": []}
    rows.update({f"at {t:g}": [] for t in thresholds})
    rows["depends on the threshold"] = []
    for learner in judged[thresholds[0]]:
        for key in QUESTIONS:
            words = [tests_of(judged[t][learner])[key][0] for t in thresholds]
            rows["fine-tuned by"].append(LEARNER_WORDS[learner])
            rows["question"].append(QUESTIONS[key])
            for t, w in zip(thresholds, words, strict=True):
                rows[f"at {t:g}"].append(w)
            rows["depends on the threshold"].append("yes" if len(set(words)) > 1 else "no")
    return rows


def thresholds_json(result: FinetuneResult, thresholds: tuple[float, ...] = THRESHOLDS) -> dict:
    """``finetune --json``'s ``thresholds``: per threshold, per learner, each test's word and power."""
    out = {}
    for t in thresholds:
        out[f"{t:g}"] = {
            learner: {key: {"word": w, "power": p} for key, (w, p, _, _) in tests_of(v).items()}
            for learner, v in at_threshold(result, t).verdicts().items()
        }
    return out
