"""One progress protocol, ``on_progress(done, total)``; False stops: a training keeps the run so far,
a study raises Cancelled, a seed-block training yields no more blocks."""

from __future__ import annotations

import pytest

from rlinf.core.cancel import Cancelled
from rlinf.core.config import TrainConfig
from rlinf.core.seed_blocks import BlockTraining
from rlinf.core.training import train
from rlinf.study.goals import goals_experiment
from rlinf.study.multigoal import MultiGoalConfig
from rlinf.study.robustness import RobustConfig, robustness
from rlinf.study.sweep import beta_sweep
from ui.jobs import Tally

SMALL = TrainConfig(episodes=120, seeds=2, max_steps=200)


class Until:
    """Records every count; answers False from the ``stop_at``-th call on (None: never)."""

    def __init__(self, stop_at: int | None = None) -> None:
        self.calls: list[tuple[int, int]] = []
        self.stop_at = stop_at

    def __call__(self, done: int, total: int) -> bool:
        self.calls.append((done, total))
        return self.stop_at is None or len(self.calls) < self.stop_at


def test_a_training_counts_its_chunks_and_stops_where_told() -> None:
    whole = Until()
    assert train(SMALL, chunk_episodes=50, on_progress=whole).episodes_done == 120
    assert whole.calls == [(50, 120), (100, 120), (120, 120)]
    cut = Until(stop_at=2)
    run = train(SMALL, chunk_episodes=50, on_progress=cut)
    assert run.episodes_done == 100 and cut.calls == [(50, 120), (100, 120)]
    silent = train(SMALL, chunk_episodes=50, on_progress=lambda done, total: None)  # None goes on
    assert silent.episodes_done == 120


def test_a_seed_block_training_yields_no_block_after_a_stop() -> None:
    config = SMALL.with_(seeds=8, episodes=30)
    counted = Until()
    training = BlockTraining(config)
    blocks = list(training.blocks(counted))
    assert sum(b.config.seeds for b in blocks) == 8 and counted.calls[-1] == (8, 8)
    firsts = [done for done, _ in counted.calls]
    assert firsts == sorted(firsts) and len(firsts) == len(blocks)
    assert len(blocks) >= 4  # blocks of at most ceil(8 / (4 cores)) seeds
    cut = list(BlockTraining(config).blocks(Until(stop_at=1)))
    assert len(cut) == 1


@pytest.mark.parametrize(
    "study, units",
    [
        (lambda p: beta_sweep("CliffWalking-v1", [1.0, 10.0], seeds=1, episodes=30, on_progress=p), 3),
        (lambda p: robustness(RobustConfig(betas=(1.0,), seeds=1, train=TrainConfig(episodes=20)), p), 3),
        (lambda p: goals_experiment(MultiGoalConfig(seeds=2, pretrain_episodes=10, n_rollouts=5), on_progress=p), 2),
    ],
    ids=["sweep", "robustness", "goals"],
)
def test_a_study_counts_its_units_and_a_stop_cancels_it(study, units: int) -> None:
    counted = Until()
    study(counted)
    assert counted.calls == [(k, units) for k in range(1, units + 1)]
    stopped = Until(stop_at=1)
    with pytest.raises(Cancelled):
        study(stopped)
    assert stopped.calls == [(1, units)]


def test_a_page_tally_keeps_the_latest_pair_and_never_stops() -> None:
    tally = Tally(total=4)
    assert tally.count == (0, 4) and tally.fraction == 0.0
    assert tally(3, 4) is True and tally.count == (3, 4) and tally.fraction == 0.75
    assert tally(5, 4) and tally.fraction == 1.0 and Tally(total=0).fraction == 0.0
