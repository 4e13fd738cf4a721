"""goals / finetune hold --size and --seed to stated ranges (the seed range is TrainConfig's),
refused in one line before anything is built, and --help says them."""

from __future__ import annotations

from pathlib import Path

import pytest

from rlinf.core.config import MAX_SEED, RANGES
from rlinf.study.multigoal import MAX_SIZE, SIZE_RANGE
from tests.cli_in_process import rlinf

TINY = ("--seeds", "1", "--episodes", "1")


BAD = {
    "size above the ceiling": (("--size", str(MAX_SIZE + 2)), SIZE_RANGE),
    "even size": (("--size", "10"), SIZE_RANGE),
    "seed beyond 2**62": (("--seed", str(10**20)), RANGES["seed"]),
    "last seed beyond 2**62": (("--seed", str(MAX_SEED), "--seeds", "2"), "last seed"),
}


@pytest.mark.parametrize("command", ["goals", "finetune"])
@pytest.mark.parametrize("case", list(BAD))
def test_out_of_range_size_and_seed_exit_2_in_one_line(tmp_path: Path, command: str, case: str) -> None:
    flags, said = BAD[case]
    proc = rlinf(tmp_path, command, *TINY, *flags, "--out", "out.csv")
    assert proc.returncode == 2, (proc.stdout, proc.stderr)
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and said in lines[0], proc.stderr
    assert not (tmp_path / "out.csv").exists()


@pytest.mark.parametrize("command", ["goals", "finetune"])
def test_help_states_the_ranges(tmp_path: Path, command: str) -> None:
    text = " ".join(rlinf(tmp_path, command, "--help").stdout.split())
    assert SIZE_RANGE in text and f"in 0..{MAX_SEED}" in text
