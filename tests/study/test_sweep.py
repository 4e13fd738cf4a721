"""β sweeps and the exact theory curve: the CSV contract, finite values, soft reducing to hard."""

from __future__ import annotations

import math

import numpy as np
import pytest

from rlinf.cli import main
from rlinf.core.config import ConfigError, parse_betas
from rlinf.store.export import to_csv_text
from rlinf.study.sweep import SWEEP_COLUMNS, beta_sweep, hard_level, step_balance, theory_curve
from rlinf.viz.figures import beta_figure

CONTRACT = (
    "env,algo,beta,gamma,alpha,seeds,episodes,tail,band,max_steps,"
    "return_mean,return_lo,return_hi,length_mean,length_lo,length_hi,"
    "entropy_mean,entropy_lo,entropy_hi,truncated,exact_return,exact_length,exact_entropy"
)
TINY = dict(seeds=2, episodes=30, tail=10, max_steps=300)
"""Small enough to train in well under a second: the checks are on shape and meaning, not on learning."""


@pytest.fixture(scope="module")
def sweep():
    return beta_sweep("CliffWalking-v1", [1.0, 10.0], **TINY)


def test_sweep_csv_header_is_the_documented_contract(sweep):
    text = to_csv_text(SWEEP_COLUMNS, sweep.to_table())
    assert text.splitlines()[0] == CONTRACT
    assert len(text.splitlines()) == 1 + 2 + 1  # header, one row per beta, the q row


def test_sweep_rows_are_finite_and_the_hard_row_has_no_beta(sweep):
    table = sweep.to_table()
    assert list(table["algo"]) == ["soft", "soft", "q"]
    assert table["beta"][:2].tolist() == [1.0, 10.0] and math.isnan(table["beta"][2])
    for metric in ("return", "length", "entropy"):
        for part in ("mean", "lo", "hi"):
            assert np.isfinite(table[f"{metric}_{part}"]).all(), f"{metric}_{part}"
        assert np.all(table[f"{metric}_lo"] <= table[f"{metric}_mean"] + 1e-12)
        assert np.all(table[f"{metric}_mean"] <= table[f"{metric}_hi"] + 1e-12)
        assert np.isfinite(table[f"exact_{metric}"]).all()
    assert np.all((table["truncated"] >= 0) & (table["truncated"] <= 1))
    assert table["max_steps"].tolist() == [300] * 3 and table["tail"].tolist() == [10] * 3
    assert table["exact_return"][2] == pytest.approx(-13.0)
    assert table["length_mean"][0] <= 300  # the cap holds


def test_exact_soft_policy_reduces_to_hard_as_beta_grows():
    curve = theory_curve("CliffWalking-v1", [1.0, 3.0, 10.0, 100.0], gamma=0.95)
    hard = hard_level("CliffWalking-v1", gamma=0.95)
    assert hard.expected_return == pytest.approx(-13.0) and hard.expected_length == pytest.approx(13.0)
    assert curve["expected_return"][-1] == pytest.approx(-13.0, abs=1e-9)
    assert curve["expected_length"][0] > 1000  # beta = 1 wanders: ln 4 > 1
    assert np.all(np.diff(curve["expected_length"]) < 0)
    assert np.all(np.diff(curve["mean_entropy"]) < 0)
    assert curve["v_start"][-1] == pytest.approx(-9.7332, abs=1e-3)  # hard V(start) at gamma 0.95


def test_step_balance_explains_the_wandering(cliff_mdp):
    bal = step_balance(cliff_mdp)
    assert bal.entropy_bonus == pytest.approx(math.log(4))
    assert bal.step_reward == -1.0
    assert bal.threshold_beta == pytest.approx(math.log(4))
    assert bal.net(1.0) == pytest.approx(math.log(4) - 1) and bal.net(2.0) < 0


@pytest.mark.parametrize("text", ["a,b", "0", "-1", "", "1,inf", "1,nan"])
def test_parse_betas_refuses_what_is_not_a_positive_number(text):
    with pytest.raises(ConfigError):
        parse_betas(text)


def test_parse_betas_reads_a_grid():
    assert parse_betas(" 0.1, 1 ,10,") == (0.1, 1.0, 10.0)


def test_beta_figure_draws_negative_returns_as_magnitudes_on_log_axes():
    betas = np.array([1.0, 10.0, 100.0])
    fig = beta_figure(
        betas,
        {"soft": np.array([-1000.0, -20.0, -13.0])},
        y_title="return",
        title="t",
        hlines={"hard": -13.0},
        log_y=True,
    )
    assert fig.layout.xaxis.type == "log" and fig.layout.yaxis.type == "log"
    assert fig.data[0].y.tolist() == [1000.0, 20.0, 13.0] and fig.data[1].y.tolist() == [13.0, 13.0]
    mixed = beta_figure(betas, {"x": np.array([-1.0, 0.0, 1.0])}, y_title="y", title="t", log_y=True)
    assert mixed.layout.yaxis.type != "log"


def test_cli_sweep_writes_the_csv(tmp_path, capsys):
    out = tmp_path / "sweep.csv"
    argv = ["sweep", "--betas", "1,10", "--seeds", "1", "--episodes", "20", "--max-steps", "300", "--out", str(out)]
    assert main(argv) == 0
    lines = out.read_text().splitlines()
    assert lines[0] == CONTRACT and len(lines) == 4
    assert "wrote" in capsys.readouterr().out


@pytest.mark.parametrize("betas", ["a,b", "0", "-1"])
def test_cli_sweep_bad_betas_exit_2_with_one_line(tmp_path, capsys, betas):
    out = tmp_path / "sweep.csv"
    assert main(["sweep", "--betas", betas, "--episodes", "5", "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("rlinf sweep: error:") and "\n" not in err
    assert not out.exists()
