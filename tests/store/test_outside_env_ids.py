"""An env id from outside (an imported file, a flag, a page) never picks a module to import.

gymnasium imports ``module`` for an id written ``module:Env-v0``. Each test writes such a module
into a temporary directory on the import path: importing it leaves a mark file. The id must be
refused in one line and the mark must not appear.
"""

from __future__ import annotations

import os
import secrets
import subprocess
import sys
from pathlib import Path

import pytest
from streamlit.testing.v1 import AppTest

from rlinf.core.config import TrainConfig
from rlinf.core.mdp import EnvError, check_env_id, make_env
from rlinf.store import saving, transfer
from rlinf.store.export import TableFileError
from rlinf.store.runstore import RunStore

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture
def probe(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> tuple[str, Path]:
    """(a module name on sys.path whose import writes a mark file, that file)."""
    name = f"rlinf_probe_{secrets.token_hex(4)}"
    folder = tmp_path / "probe"
    folder.mkdir()
    mark = folder / "MARK"
    (folder / f"{name}.py").write_text(f"from pathlib import Path\nPath({str(mark)!r}).write_text('imported')\n")
    monkeypatch.syspath_prepend(str(folder))
    return name, mark


def crafted_csv(store: RunStore, env: str) -> bytes:
    """A well-formed episodes CSV whose env column names ``env``."""
    saving.train_and_save(TrainConfig(episodes=5, seeds=1, max_steps=50), store, "crafted")
    text = transfer.episodes_csv(store, ["crafted"])
    store.delete(["crafted"])
    return text.replace("CliffWalking-v1", env).encode()


def test_the_gate_refuses_module_ids_and_unregistered_ids(probe) -> None:
    name, mark = probe
    for env_id in (f"{name}:X-v0", f"{name}:CliffWalking-v1", "NoSuchEnv-v0", "CliffWalking"):
        with pytest.raises(EnvError) as err:
            make_env(env_id)
        assert "\n" not in str(err.value) and "unknown env" in str(err.value)
    assert not mark.exists() and name not in sys.modules
    assert check_env_id("CliffWalking-v1") == "CliffWalking-v1"


def test_the_library_import_refuses_a_module_id_before_building(db: Path, probe) -> None:
    name, mark = probe
    with RunStore(db) as store:
        data = crafted_csv(store, f"{name}:X-v0")
        with pytest.raises(TableFileError) as err:
            transfer.import_csv(store, data)
        assert "\n" not in str(err.value) and "module:Env" in str(err.value)
        assert store.list_runs() == []
    assert not mark.exists() and name not in sys.modules


def test_the_cli_import_refuses_a_module_id_in_one_line(tmp_path: Path, db: Path, probe) -> None:
    name, mark = probe
    with RunStore(db) as store:
        (tmp_path / "crafted.csv").write_bytes(crafted_csv(store, f"{name}:X-v0"))
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(mark.parent), str(ROOT)])}
    for args in (["runs", "import", "crafted.csv"], ["train", "--env", f"{name}:X-v0", "--out", "e.csv"]):
        proc = subprocess.run(
            [sys.executable, "-m", "rlinf", *args], cwd=tmp_path, env=env, capture_output=True, text=True, timeout=120
        )
        assert proc.returncode == 2, proc.stderr
        assert len(proc.stderr.strip().splitlines()) == 1 and "unknown env" in proc.stderr
        assert not mark.exists()


def test_the_run_library_upload_refuses_a_module_id(db: Path, probe) -> None:
    name, mark = probe
    with RunStore(db) as store:
        data = crafted_csv(store, f"{name}:X-v0")
    at = AppTest.from_file(str(ROOT / "app.py"), default_timeout=60)
    at.run()
    at.switch_page("pages/library.py")
    at.run()
    at.file_uploader[0].set_value(("crafted.csv", data, "text/csv")).run()
    at.button(key="lib-import").click().run()
    assert not at.exception, at.exception
    errors = [e.value for e in at.error]
    assert len(errors) == 1 and "unknown env" in errors[0] and "\n" not in errors[0], errors
    assert not mark.exists() and name not in sys.modules
