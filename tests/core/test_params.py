"""One spec per parameter (rlinf.core.params on TrainConfig's fields): a default or a range
changed in that one place reaches the Train page's form, the CLI's --help and validation."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from rlinf.core.config import PARAMS, RANGES, ConfigError, TrainConfig
from rlinf.core.params import Range

ROOT = Path(__file__).resolve().parents[2]


def test_ranges_are_written_from_the_specs_and_enforced_by_them():
    assert RANGES["alpha"] == "(0, 1]" == PARAMS["alpha"].range.text
    assert RANGES["episodes"] == "1..1,000,000"
    assert RANGES["eps_decay"] == "a finite number >= 0"
    with pytest.raises(ConfigError, match=r"^alpha must be in \(0, 1\], got 0$"):
        TrainConfig(alpha=0).validate()
    with pytest.raises(ConfigError, match=r"^eps-decay must be a finite number >= 0, got nan$"):
        TrainConfig(eps_decay=float("nan")).validate()
    with pytest.raises(ConfigError, match=r"^episodes must be in 1..1,000,000, got 2.5$"):
        TrainConfig(episodes=2.5).validate()


def test_a_range_holds_its_ends_as_written():
    half_open = Range(0, 1, open_low=True)
    assert [half_open.holds(v) for v in (0, 1e-9, 1, 1.0000001, float("nan"), True)] == [
        False,
        True,
        True,
        False,
        False,
        False,
    ]
    assert Range(1, 10, whole=True).holds(3) and not Range(1, 10, whole=True).holds(3.5)


@pytest.mark.slow  # a copy of the tree, a CLI process and an AppTest in it
def test_changing_a_default_and_a_range_in_one_place_reaches_form_cli_and_validation(tmp_path):
    for name in ("rlinf", "ui", "pages", "app.py", ".streamlit"):
        source = ROOT / name
        if source.is_dir():
            shutil.copytree(source, tmp_path / name, ignore=shutil.ignore_patterns("__pycache__"))
        elif source.exists():
            shutil.copy(source, tmp_path / name)
    config = tmp_path / "rlinf" / "core" / "config.py"
    text = config.read_text()
    declared = (
        'alpha: float = param(\n        0.8, label="α (step size)", symbol="α", doc="step size α", '
        "range=Range(0, 1, open_low=True)"
    )
    assert text.count(declared) == 1  # the one place α is declared
    config.write_text(text.replace(declared, declared.replace("0.8", "0.7").replace("Range(0, 1,", "Range(0, 0.9,")))
    code = """
import contextlib, io, sys
from streamlit.testing.v1 import AppTest
from rlinf.cli import main
from rlinf.core.config import ConfigError, TrainConfig
help_text = io.StringIO()
with contextlib.redirect_stdout(help_text), contextlib.suppress(SystemExit):
    main(["train", "--help"])
print("cli", " ".join(help_text.getvalue().split()))
try:
    TrainConfig(alpha=0.95).validate()
except ConfigError as exc:
    print("validate", exc)
at = AppTest.from_file("app.py", default_timeout=60)
at.run()
alpha = at.number_input(key="alpha")
print("form", alpha.value, alpha.help)
"""
    done = subprocess.run(
        [sys.executable, "-c", code],
        cwd=tmp_path,
        env={"PATH": "/usr/bin:/bin", "RLINF_DB": str(tmp_path / "db.sqlite"), "HOME": str(tmp_path)},
        capture_output=True,
        text=True,
        timeout=300,
    )
    lines = dict(line.split(" ", 1) for line in done.stdout.splitlines() if " " in line)
    assert done.returncode == 0, done.stderr[-2000:]
    assert "--alpha ALPHA step size α; allowed: (0, 0.9] (default 0.7)" in lines["cli"]
    assert lines["validate"] == "alpha must be in (0, 0.9], got 0.95"
    assert lines["form"] == "0.7 Allowed: (0, 0.9]"
