"""Run labels follow the live values and never collide."""

from rlinf.core.config import TrainConfig
from rlinf.core.events import Event
from rlinf.core.labels import changes_summary, default_label, distinct, run_label

SOFT = TrainConfig(algo="soft", beta=1.0)


def ev(param: str, value, episode: int = 0) -> Event:
    return Event(episode, param, value)


def test_an_untouched_run_keeps_its_name():
    assert run_label(SOFT, []) == default_label(SOFT) == "Soft Q-learning β=1"
    assert run_label(TrainConfig(algo="q"), []) == "Q-learning"


def test_a_tweaked_beta_is_no_longer_the_old_beta():
    assert run_label(SOFT, [ev("beta", 10.0, 650)]) == "Soft Q-learning β 1→10"
    assert run_label(SOFT, [ev("beta", v) for v in (2.0, 3.0, 4.0, 5.0)]) == "Soft Q-learning β 1→…→5"
    assert run_label(SOFT, [ev("beta", 1.0)]) == "Soft Q-learning β=1"  # the same value changes nothing


def test_every_change_is_named_and_a_custom_name_keeps_them():
    events = [ev("beta", 10.0), ev("epsilon", 0.05), ev("alpha", 0.3), ev("edit", "{}"), ev("edit", "{}")]
    assert run_label(SOFT, events) == "Soft Q-learning β 1→10 · ε→0.05 · α 0.8→0.3 · world edited ×2"
    assert run_label(SOFT, events[:2], custom="mine") == "mine · β 1→10 · ε→0.05"
    assert changes_summary(events) == "β, ε, α tweaked · world edited ×2" and changes_summary([]) == ""


def test_two_runs_never_share_one_label():
    assert distinct(["Q-learning", "Q-learning", "SARSA"], ["q-aaaaaa", "q-bbbbbb", "s"]) == [
        "Q-learning · aaaaaa",
        "Q-learning · bbbbbb",
        "SARSA",
    ]
