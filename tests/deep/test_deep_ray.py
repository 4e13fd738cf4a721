"""``--ray`` for the deep commands: the same seed-block cells as Ray tasks give the local output
byte for byte (a seed's numbers depend on its block, never on where the block ran; XLA is held
to one thread in the driver and, inherited, in Ray's workers)."""

from __future__ import annotations

import csv
import json

import pytest

from rlinf.cli.main import main


def test_train_on_ray_writes_the_local_csv_byte_for_byte(ray_session, tmp_path, capsys):
    local, on_ray = tmp_path / "local.csv", tmp_path / "ray.csv"
    argv = ["deep", "train", "--algo", "soft-dqn", "--seeds", "10", "--steps", "600"]  # blocks of 8 and 2
    assert main([*argv, "--out", str(local)]) == 0
    assert main([*argv, "--ray", "--out", str(on_ray)]) == 0
    assert on_ray.read_bytes() == local.read_bytes()
    assert {row["seed"] for row in csv.DictReader(local.open())} == {str(s) for s in range(10)}
    out = capsys.readouterr().out.splitlines()
    assert out[0] == out[1]  # the summaries too


@pytest.mark.parametrize(
    "argv",
    [
        ["goals", "--pair", "discrete", "--seeds", "2", "--blocks", "2", "--steps", "480", "--rollouts", "4"],
        ["finetune", "--fine-tuner", "soft-dqn", "--seeds", "2", "--blocks", "2", "--steps", "480",
         "--finetune-steps", "400"],
    ],
)  # fmt: skip
def test_goals_and_finetune_on_ray_report_the_local_numbers(ray_session, argv, capsys):
    assert main(["deep", *argv, "--json"]) == 0
    assert main(["deep", *argv, "--json", "--ray"]) == 0
    local, on_ray = (json.loads(line) for line in capsys.readouterr().out.splitlines())
    local.pop("seconds"), on_ray.pop("seconds")
    assert on_ray == local
