"""One error type for the user's mistakes (rlinf.core.errors.UserError): the CLI and the pages
catch it and only it, so a real bug is never dressed up as bad input."""

from __future__ import annotations

import argparse
from pathlib import Path

import pytest
from streamlit.testing.v1 import AppTest

from rlinf.cli import main
from rlinf.cli import train as train_command
from rlinf.core import config as config_module
from rlinf.core.config import ConfigError
from rlinf.core.errors import NotFound, UserError
from rlinf.core.exact import SolverError
from rlinf.core.mdp import EnvError
from rlinf.live import CapacityError, NotOwnerError
from rlinf.store.demos import DemoLimit, NotOwner
from rlinf.store.files import TableFileError
from rlinf.store.runstore import RunStore, StoreError

APP = str(Path(__file__).resolve().parents[2] / "app.py")


@pytest.mark.parametrize(
    "cls", [ConfigError, EnvError, SolverError, StoreError, TableFileError, CapacityError, NotOwnerError, DemoLimit]
)
def test_every_refusal_is_a_user_error(cls):
    assert issubclass(cls, UserError)


def test_a_missing_run_says_so_in_plain_words(db):
    with RunStore(db) as store, pytest.raises(NotFound) as missing:
        store.get_run("nope")
    assert isinstance(missing.value, KeyError)
    assert str(missing.value).startswith("no run 'nope' in ")  # no KeyError quotes around it
    assert issubclass(NotOwner, UserError)


def test_bad_input_exits_2_with_one_line(capsys):
    assert main(["train", "--episodes", "5"]) == 2  # neither --out nor --save
    assert capsys.readouterr().err == "rlinf train: error: give --out FILE, --save, or both\n"


def test_a_bug_in_a_command_is_not_reported_as_a_usage_error(monkeypatch, capsys):
    def planted(args: argparse.Namespace) -> int:
        return 1 // 0

    monkeypatch.setattr(train_command, "_train", planted)
    with pytest.raises(ZeroDivisionError):
        main(["train", "--episodes", "5"])
    assert capsys.readouterr().err == ""


def test_a_bug_behind_the_start_button_reaches_the_section_guard(db, monkeypatch):
    at = AppTest.from_file(APP, default_timeout=60)
    at.run()
    monkeypatch.setattr(config_module.TrainConfig, "validate", lambda self: 1 // 0)
    at.button(key="start").click().run()
    errors = [e.value for e in at.error]
    assert errors == ["The form could not be shown: ZeroDivisionError (the server's log has the details)"]
