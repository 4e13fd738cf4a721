"""The deep commands' flags come from one spec per parameter (rlinf.deep.settings): ``--help``
shows each spec's range, and a value outside it is one line naming the flag and the range, exit 2,
before any JAX work."""

from __future__ import annotations

import pytest

from rlinf.cli.main import main
from rlinf.core.params import params_of
from rlinf.deep.settings import FinetuneSettings, GoalsSettings, TrainSettings, flag_of

COMMANDS = {"train": TrainSettings, "goals": GoalsSettings, "finetune": FinetuneSettings}


@pytest.mark.parametrize("action", COMMANDS)
def test_help_shows_every_specs_range_and_choices(action, capsys):
    with pytest.raises(SystemExit):
        main(["deep", action, "--help"])
    shown = " ".join(capsys.readouterr().out.split())  # argparse wraps lines
    cls = COMMANDS[action]
    for name, spec in params_of(cls).items():
        assert flag_of(name, cls) in shown
        assert " ".join(spec.doc.split()) in shown
        if spec.range is not None:
            assert spec.range.text in shown, name
        for choice in spec.choices:
            assert str(choice) in shown


@pytest.mark.parametrize(
    ("argv", "says"),
    [
        (["train", "--algo", "dqn", "--seeds", "0"], "--seeds must be in 1..256, got 0"),
        (["train", "--algo", "dqn", "--seeds", "257"], "--seeds must be in 1..256, got 257"),
        (["train", "--algo", "sac", "--gamma", "1"], "--gamma must be in [0, 1), got 1.0"),
        (["train", "--algo", "sac", "--gamma", "-0.1"], "--gamma must be in [0, 1), got -0.1"),
        (["train", "--algo", "sac", "--beta", "0"], "--beta must be a finite number > 0, got 0.0"),
        (["train", "--algo", "dqn", "--max-steps", "0"], "--max-steps must be in 1..100,000, got 0"),
        (["train", "--algo", "sac", "--actuation-cost", "nan"], "--actuation-cost must be a finite number >= 0"),
        (["train", "--algo", "dqn", "--first-seed", "-1"], "--first-seed must be in 0..4,294,967,295, got -1"),
        (["goals", "--blocks", "0"], "--blocks must be in 1..8, got 0"),
        (["goals", "--rollouts", "5000"], "--rollouts must be in 1..4,096, got 5000"),
        (["goals", "--steps", "0"], "--steps must be in 1..5,000,000, got 0"),
        (["goals", "--first-seed", "4294967290"], "the last seed) must be at most 4,294,967,295"),
        (["finetune", "--steps", "0"], "--steps must be in 1..5,000,000, got 0"),
        (["finetune", "--finetune-steps", "5000001"], "--finetune-steps must be in 1..5,000,000, got 5000001"),
        (["finetune", "--beta", "inf"], "--beta must be a finite number > 0, got inf"),
    ],
)
def test_a_value_outside_its_range_is_one_line_naming_flag_and_range(argv, says, capsys):
    assert main(["deep", *argv]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and says in err, err
    assert err.startswith(f"rlinf deep {argv[0]}: error: ")


def test_the_studies_run_on_the_specs_dataclasses():
    from rlinf.deep import finetune, goals

    assert goals.Settings is GoalsSettings and finetune.Settings is FinetuneSettings
    assert params_of(FinetuneSettings)["pretrain_steps"].flag == "steps"  # the flag the command always had
