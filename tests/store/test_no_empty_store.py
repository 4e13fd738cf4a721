"""Commands refused before anything is saved leave no run store file behind."""

from __future__ import annotations

from pathlib import Path

import pytest

from tests.cli_in_process import rlinf

REFUSED = {
    "show of a missing id": ["runs", "show", "nosuch"],
    "export of a missing id": ["runs", "export", "nosuch", "--out", "e.csv"],
    "delete of a missing id": ["runs", "delete", "nosuch"],
    "continue of a missing id": ["runs", "continue", "nosuch"],
    "sweep --save with a beta twice": [
        "sweep",
        "--betas",
        "1,1",
        "--seeds",
        "1",
        "--episodes",
        "5",
        "--save",
        "--out",
        "s.csv",
    ],  # fmt: skip
}


@pytest.mark.parametrize("case", list(REFUSED))
def test_a_refused_command_creates_no_store(tmp_path: Path, case: str, monkeypatch: pytest.MonkeyPatch) -> None:
    db = tmp_path / "runs.sqlite"
    monkeypatch.setenv("RLINF_DB", str(db))
    proc = rlinf(tmp_path, *REFUSED[case])
    assert proc.returncode == 2, (proc.stdout, proc.stderr)
    assert len(proc.stderr.strip().splitlines()) == 1, proc.stderr
    assert list(tmp_path.iterdir()) == [], list(tmp_path.iterdir())


def test_list_of_no_store_says_so_and_creates_none(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    db = tmp_path / "runs.sqlite"
    monkeypatch.setenv("RLINF_DB", str(db))
    proc = rlinf(tmp_path, "runs", "list")
    assert (proc.returncode, proc.stdout) == (0, f"no runs in {db}\n")
    assert not db.exists()


@pytest.mark.parametrize(
    "content", [b"not,an,episodes,csv\n1,2,3,4\n", b"PAR1 not really parquet PAR1"], ids=["csv", "parquet"]
)
def test_a_refused_import_leaves_no_store(tmp_path: Path, monkeypatch: pytest.MonkeyPatch, content: bytes) -> None:
    db = tmp_path / "store" / "runs.sqlite"
    db.parent.mkdir()
    monkeypatch.setenv("RLINF_DB", str(db))
    bad = tmp_path / "bad.file"
    bad.write_bytes(content)
    proc = rlinf(tmp_path, "runs", "import", str(bad))
    assert proc.returncode == 2, (proc.stdout, proc.stderr)
    assert len(proc.stderr.strip().splitlines()) == 1, proc.stderr
    assert list(db.parent.iterdir()) == [], list(db.parent.iterdir())
