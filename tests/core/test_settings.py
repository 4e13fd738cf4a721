"""RLINF_* limits from the environment: a value that is not usable stops with one line naming it."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

from rlinf.core import settings


@pytest.mark.parametrize("raw, expected", [("12", 12), (" 7 ", 7), ("", 5)])
def test_a_whole_number_is_read_and_empty_means_the_default(monkeypatch, raw, expected):
    monkeypatch.setenv("RLINF_TEST_N", raw)
    assert settings.whole("RLINF_TEST_N", 5) == expected


def test_an_unset_variable_is_the_default(monkeypatch):
    monkeypatch.delenv("RLINF_TEST_N", raising=False)
    assert settings.whole("RLINF_TEST_N", 5) == 5
    assert settings.number("RLINF_TEST_N", 2.5) == 2.5


@pytest.mark.parametrize("raw", ["abc", "1.5", "0", "-3", "1e3"])
def test_a_bad_whole_number_names_the_variable_and_what_it_allows(monkeypatch, raw):
    monkeypatch.setenv("RLINF_TEST_N", raw)
    with pytest.raises(settings.SettingError, match=rf"^RLINF_TEST_N must be a whole number >= 1, got '{raw}'$"):
        settings.whole("RLINF_TEST_N", 5)


@pytest.mark.parametrize("raw", ["x", "nan", "inf", "-1"])
def test_a_bad_number_is_refused(monkeypatch, raw):
    monkeypatch.setenv("RLINF_TEST_X", raw)
    with pytest.raises(settings.SettingError, match="^RLINF_TEST_X must be a number >= 0, got "):
        settings.number("RLINF_TEST_X", 1.0)


def test_above_refuses_the_bound_itself(monkeypatch):
    monkeypatch.setenv("RLINF_TEST_X", "0")
    with pytest.raises(settings.SettingError, match="must be a number > 0"):
        settings.number("RLINF_TEST_X", 1.0, above=True)
    monkeypatch.setenv("RLINF_TEST_X", "0.5")
    assert settings.number("RLINF_TEST_X", 1.0, above=True) == 0.5


def test_the_cli_reports_an_unusable_limit_in_one_line_with_exit_status_2():
    env = {**os.environ, "RLINF_MAX_SEED_EPISODES": "lots"}  # read as the configuration is imported
    done = subprocess.run(
        [sys.executable, "-m", "rlinf", "solve", "--env", "CliffWalking-v1"], env=env, capture_output=True, text=True
    )
    assert (done.returncode, done.stdout) == (2, "")
    assert done.stderr.splitlines() == ["rlinf: error: RLINF_MAX_SEED_EPISODES must be a whole number >= 1, got 'lots'"]
