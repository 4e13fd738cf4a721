"""The README's notebook example runs as printed, and what it promises holds: a DataFrame with
the episodes CSV's columns, the dashboard's figure, the exact solution; ``import rlinf`` light."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest

import rlinf
from rlinf.core.columns import EPISODE_COLUMNS, Q_COLUMNS
from rlinf.core.config import ConfigError

ROOT = Path(__file__).resolve().parents[2]


def readme_example() -> str:
    section = (ROOT / "README.md").read_text().split("## In a notebook", 1)[1]
    return re.search(r"```python\n(.*?)```", section, re.S).group(1)


def test_the_readme_example_runs_and_gives_what_it_says():
    namespace: dict = {}
    exec(compile(readme_example(), "README.md", "exec"), namespace)
    r, exact = namespace["r"], namespace["exact"]
    assert list(r.episodes.columns) == list(EPISODE_COLUMNS)
    assert len(r.episodes) == 5 * 1000 and sorted(r.episodes["seed"].unique()) == [0, 1, 2, 3, 4]
    assert (r.episodes["beta"] == 10).all() and (r.episodes["algo"] == "soft").all()
    assert list(r.q.columns) == list(Q_COLUMNS)
    figure = r.plot()
    assert figure.layout.title.text.endswith("return") and len(figure.data) >= 2  # the mean and its band
    assert exact.v_start == pytest.approx(-9.733, abs=1e-3)
    assert exact.evaluate().expected_return == pytest.approx(-13.0)


def test_the_episodes_frame_is_the_csv_table():
    r = rlinf.train(algo="q", seeds=2, episodes=30)
    pd.testing.assert_frame_equal(r.episodes, pd.DataFrame(r.run.episode_table()), check_dtype=True)
    assert r.episodes["beta"].isna().all()  # Q-learning has no β: an empty CSV cell, NaN here


def test_bad_input_says_what_was_wrong():
    with pytest.raises(ConfigError, match="beta"):
        rlinf.train(algo="soft", beta=-1)
    with pytest.raises(TypeError, match="unknown TrainConfig field"):
        rlinf.train(algo="soft", temperature=3)


def test_import_rlinf_loads_no_kernel_plotting_or_dataframe_library():
    code = "import sys, rlinf; print(sorted(m for m in ('numba', 'plotly', 'pandas', 'pyarrow') if m in sys.modules))"
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert out.stdout.strip() == "[]", out.stderr[-2000:]
