"""Sweeps on Ray: on a local Ray with 2 worker processes (loopback only) the sweep CSV is the
local one byte for byte; a cell whose worker dies is retried and arrives once; without Ray
installed, --ray exits 2 with one line naming the extra."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from rlinf.cli import main
from rlinf.core.config import TrainConfig
from rlinf.core.training import train
from rlinf.store import saving
from rlinf.store.runstore import RunStore
from rlinf.study.distributed import CellGather, ray_map, seed_blocks, train_cell

ROOT = Path(__file__).resolve().parents[2]
SWEEP = [
    "sweep",
    "--betas",
    "0.5,4",
    "--seeds",
    "11",
    "--seed",
    "3",
    "--episodes",
    "150",
    "--max-steps",
    "500",
]


def test_a_sweep_on_ray_writes_the_local_csv_byte_for_byte(ray_session, tmp_path: Path):
    local, on_ray = tmp_path / "local.csv", tmp_path / "ray.csv"
    assert main([*SWEEP, "--out", str(local)]) == 0
    assert main([*SWEEP, "--ray", "--out", str(on_ray)]) == 0  # the session above: 2 CPUs
    assert on_ray.read_bytes() == local.read_bytes()
    assert local.read_text().count("\n") == 4  # header, two betas, the q row
    assert {n["NodeManagerAddress"] for n in ray_session.nodes()} == {"127.0.0.1"}


GOALS = ["goals", "--seeds", "11", "--seed", "2", "--episodes", "60", "--rollouts", "4", "--size", "5"]
FINETUNE = ["finetune", "--seeds", "9", "--pretrain", "40", "--episodes", "12", "--size", "5", "--hold", "2"]


@pytest.mark.parametrize("command", [GOALS, FINETUNE], ids=["goals", "finetune"])
def test_goals_and_finetune_on_ray_write_the_local_csv_byte_for_byte(ray_session, tmp_path: Path, command):
    local, on_ray = tmp_path / "local.csv", tmp_path / "ray.csv"
    assert main([*command, "--out", str(local)]) == 0
    assert main([*command, "--ray", "--out", str(on_ray)]) == 0  # 11 / 9 seeds: blocks of 8 and the rest
    assert on_ray.read_bytes() == local.read_bytes()
    rows = local.read_text().count("\n") - 1
    assert rows == (2 * 11 * 4 if command is GOALS else 6 * (9 * 2) * 12)  # finetune: 2 seed blocks by default


def die_once(item: tuple[str, int]) -> int:
    """Kill this worker process the first time an item is seen (a marker file remembers)."""
    marker, value = item
    if not os.path.exists(marker):
        Path(marker).touch()
        os._exit(1)
    return value * value


def test_a_cell_whose_worker_dies_is_retried_and_arrives_once(ray_session, tmp_path: Path):
    from rlinf.study.distributed import ray_map

    ray_session.cloudpickle.register_pickle_by_value(sys.modules[__name__])
    items = [(str(tmp_path / f"seen-{i}"), i) for i in range(4)]
    progress = []
    assert ray_map(die_once, items, on_progress=lambda done, total: progress.append((done, total))) == [0, 1, 4, 9]
    assert progress == [(1, 4), (2, 4), (3, 4), (4, 4)]
    assert all(Path(marker).exists() for marker, _ in items)


def stored(db: Path) -> dict[str, tuple]:
    """Every run in a store: its status, rows and final Q, by id."""
    with RunStore(db) as store:
        out = {}
        for record in store.list_runs():
            rows = store.episodes([record.run_id])
            as_lists = {c: [None if v != v else v for v in rows[c].tolist()] for c in rows}  # NaN beta: None
            out[record.run_id] = (record.status, as_lists, store.load_state(record.run_id).q.tolist())
        return out


def test_a_sweep_saved_on_ray_stores_each_training_once_as_locally(ray_session, tmp_path: Path, monkeypatch):
    runs = {}
    for where, extra in (("local", []), ("ray", ["--ray"])):
        monkeypatch.setenv("RLINF_DB", str(tmp_path / f"{where}.sqlite"))
        assert main([*SWEEP, *extra, "--save", "--out", str(tmp_path / f"{where}.csv")]) == 0
        runs[where] = stored(tmp_path / f"{where}.sqlite")
    assert runs["ray"] == runs["local"]
    assert sorted(runs["local"]) == sorted(
        c.default_run_id()
        for c in (
            TrainConfig(algo=a, beta=b, seeds=11, seed=3, episodes=150, max_steps=500)
            for a, b in (("q", 1.0), ("soft", 0.5), ("soft", 4.0))
        )
    )
    status, rows, _ = runs["ray"][
        TrainConfig(algo="soft", beta=4.0, seeds=11, seed=3, episodes=150, max_steps=500).default_run_id()
    ]
    assert status == "done" and len(rows["seed"]) == 11 * 150
    assert sorted(set(zip(rows["seed"], rows["episode"]))) == [(s, e) for s in range(3, 14) for e in range(150)]


def die_once_training(item: tuple[str, TrainConfig]):
    """train_cell, but the worker dies the first time it is given each cell."""
    marker, block = item
    if not os.path.exists(marker):
        Path(marker).touch()
        os._exit(1)
    return train_cell(block)


def test_a_killed_cell_is_retried_and_its_run_stored_exactly_once(ray_session, tmp_path: Path):
    ray_session.cloudpickle.register_pickle_by_value(sys.modules[__name__])
    configs = [TrainConfig(algo="q", seeds=10, episodes=40), TrainConfig(algo="soft", beta=2.0, seeds=3, episodes=40)]
    gather = CellGather(configs)
    items = [(str(tmp_path / f"seen-{k}"), block) for k, block in enumerate(gather.blocks)]
    assert len(items) == 3  # 8 + 2 seeds, then 3
    with RunStore(tmp_path / "runs.sqlite") as store:

        def arrived(k, result):
            run = gather.add(k, result)
            if run is not None:
                saving.save_trained(store, run)  # a second save of a run would raise (its id exists)

        ray_map(die_once_training, items, on_result=arrived)
    assert all(Path(marker).exists() for marker, _ in items)  # every cell's first worker died
    runs = stored(tmp_path / "runs.sqlite")
    assert sorted(runs) == sorted(c.default_run_id() for c in configs)
    for config in configs:
        local = train(config)  # the same config trained here, in one piece
        status, rows, q = runs[config.default_run_id()]
        assert status == "done" and q == local.state.q.tolist()
        want = local.episode_table()
        assert rows["seed"] == want["seed"].tolist() and rows["return"] == want["return"].tolist()
    with pytest.raises(ValueError, match="arrived twice"):
        gather.add(0, train_cell(gather.blocks[0]))


@pytest.mark.parametrize("command", [SWEEP, GOALS], ids=["sweep", "goals"])
def test_without_ray_the_flag_exits_2_naming_the_extra(tmp_path: Path, command):
    out = tmp_path / "s.csv"
    code = (
        "import sys; sys.modules['ray'] = None  # import ray raises ImportError, as when not installed\n"
        "from rlinf.cli import main\n"
        f"sys.exit(main({[*command, '--ray', 'auto', '--out', str(out)]!r}))"
    )
    done = subprocess.run(
        [sys.executable, "-c", code],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert done.returncode == 2
    assert (
        done.stderr == f"rlinf {command[0]}: error: --ray needs Ray, which is not installed: pip install 'rlinf[ray]'\n"
    )
    assert not out.exists()


def test_bench_without_ray_exits_2_before_timing_anything():
    code = (
        "import sys; sys.modules['ray'] = None  # import ray raises ImportError, as when not installed\n"
        "from bench.__main__ import main\n"
        "sys.exit(main(['--ray', 'auto']))"
    )
    done = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=60)
    assert (done.returncode, done.stdout) == (2, "")  # no table of the local part was printed
    assert done.stderr == "python -m bench: error: --ray needs Ray, which is not installed: pip install 'rlinf[ray]'\n"


def test_seed_blocks_cover_the_seeds_in_order():
    blocks = seed_blocks(TrainConfig(seed=5, seeds=19), block_seeds=8)
    assert [(b.seed, b.seeds) for b in blocks] == [(5, 8), (13, 8), (21, 3)]
    assert [s for b in blocks for s in b.seed_list] == list(range(5, 24))
    assert seed_blocks(TrainConfig(seeds=3))[0].seed_list == [0, 1, 2]
