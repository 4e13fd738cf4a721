"""The layering, kept by a tool: import-linter's contracts in pyproject.toml ([tool.importlinter])
over rlinf, ui, pages, bench and harness, and the few rules it cannot see, checked here by AST:

    bench  harness  pages  ui  rlinf.__main__  rlinf.cli  rlinf.{live | notebook}
    rlinf.{study | store | viz}  rlinf.core         (arrows point down; no cycles at any depth)

import-linter reads every import statement (inside functions too), but not app.py (a module, not
a package: "nobody imports app" is a contract; app.py's own imports are checked here) and not a
dynamic import (``importlib.import_module``, ``__import__``: refused here). Each kind of violation
is planted on a temporary copy of the tree to show the check fails on it.
"""

from __future__ import annotations

import ast
import os
import shutil
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
TREE = ("rlinf", "ui", "pages", "bench", "harness", "app.py", "pyproject.toml")
PRODUCT = ("rlinf", "ui", "pages", "app.py")
LINT_IMPORTS = str(Path(sys.executable).with_name("lint-imports"))


def lint_imports(root: Path, *contracts: str) -> subprocess.CompletedProcess:
    """import-linter over the tree at ``root`` (its cwd comes first on sys.path): every contract,
    or only those with the given ids."""
    only = [arg for contract in contracts for arg in ("--contract", contract)]
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}  # another tree's pages/ would join the namespace
    return subprocess.run(
        [LINT_IMPORTS, "--no-cache", "--no-logo", *only], cwd=root, env=env, capture_output=True, text=True, timeout=300
    )


def product_files(root: Path) -> list[Path]:
    files = []
    for name in PRODUCT:
        path = root / name
        files += [path] if path.is_file() else sorted(p for p in path.rglob("*.py") if "__pycache__" not in p.parts)
    return files


def dynamic_imports(path: Path) -> list[str]:
    """Imports import-linter cannot see: ``importlib.import_module(...)`` and ``__import__(...)``."""
    found = []
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Call):
            name = ast.unparse(node.func)
            if name in ("__import__", "import_module", "importlib.import_module"):
                found.append(f"{path.name}:{node.lineno} {name}")
    return found


def app_imports(root: Path) -> set[str]:
    """The top-level names app.py imports."""
    found = set()
    for node in ast.walk(ast.parse((root / "app.py").read_text())):
        if isinstance(node, ast.Import):
            found |= {alias.name.split(".")[0] for alias in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module:
            found.add(node.module.split(".")[0])
    return found


def rules_hold(root: Path) -> list[str]:
    """What the AST rules find wrong under ``root`` (empty when they hold)."""
    wrong = [hit for path in product_files(root) for hit in dynamic_imports(path)]
    wrong += [f"app.py imports {name}" for name in sorted(app_imports(root) & {"bench", "harness", "tests", "pages"})]
    return wrong


def test_the_contracts_hold():
    proc = lint_imports(ROOT)
    assert proc.returncode == 0, proc.stdout[-4000:] + proc.stderr[-2000:]
    assert "0 broken" in proc.stdout


def test_the_rules_import_linter_cannot_see_hold():
    assert rules_hold(ROOT) == []


def test_every_top_level_library_module_sits_in_a_layer():
    config = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["importlinter"]
    layers = next(c for c in config["contracts"] if c["type"] == "layers")["layers"]
    named = {part.strip() for layer in layers for part in layer.replace(":", "|").split("|")}
    modules = {f"rlinf.{p.stem}" for p in (ROOT / "rlinf").glob("*.py") if p.stem != "__init__"}
    modules |= {f"rlinf.{p.name}" for p in (ROOT / "rlinf").iterdir() if (p / "__init__.py").exists()}
    assert modules <= named, sorted(modules - named)


@pytest.fixture()
def copy(tmp_path: Path) -> Path:
    """The tree, copied: a violation planted here never touches the checkout."""
    for name in TREE:
        source = ROOT / name
        if source.is_dir():
            shutil.copytree(source, tmp_path / name, ignore=shutil.ignore_patterns("__pycache__"))
        else:
            shutil.copy(source, tmp_path / name)
    return tmp_path


def plant(root: Path, relative: str, line: str) -> None:
    path = root / relative
    text = path.read_text() if path.exists() else '"""Planted by tests/project/test_layers.py."""\n'
    path.write_text(text + "\n" + line + "\n")


PLANTS = {  # kind: (lines planted, the contract (its id in pyproject.toml) they break)
    "a lower layer imports a higher one": ([("rlinf/core/rng.py", "from ui import colors  # noqa")], "layers"),
    "the library imports a page": ([("rlinf/store/csvtext.py", "import pages.library  # noqa")], "layers"),
    "live runs import the CLI": (
        [("rlinf/live/run.py", "import rlinf.cli  # noqa")],
        "layers",
    ),
    "the library imports the app": ([("rlinf/core/rng.py", "import app  # noqa")], "no-app"),
    "a page imports the app": ([("pages/theory.py", "import app  # noqa")], "no-app"),
    "a cycle between siblings": (
        [("ui/text.py", "from ui import keep  # noqa"), ("ui/keep.py", "from ui import text  # noqa")],
        "acyclic",
    ),
    "a cycle between library packages": (
        [
            ("rlinf/live/run.py", "import rlinf.notebook  # noqa"),
            ("rlinf/notebook/api.py", "import rlinf.live  # noqa"),
        ],
        "acyclic",
    ),
    "the library imports streamlit": ([("rlinf/viz/plots.py", "import streamlit  # noqa")], "no-streamlit"),
    "core imports a plotting library": ([("rlinf/core/rng.py", "import plotly  # noqa")], "core-deps"),
    "a page computes with numpy": ([("pages/theory.py", "import numpy as np  # noqa")], "pages-lay-out"),
}


@pytest.mark.slow  # a copy of the tree and two import-linter runs each
@pytest.mark.parametrize("kind", sorted(PLANTS), ids=str)
def test_a_planted_violation_breaks_its_contract(copy: Path, kind: str):
    plants, contract = PLANTS[kind]
    assert lint_imports(copy, contract).returncode == 0  # the copy keeps it before the plant
    for relative, line in plants:
        plant(copy, relative, line)
    proc = lint_imports(copy, contract)
    assert proc.returncode == 1 and "1 broken" in proc.stdout, proc.stdout[-3000:]


@pytest.mark.parametrize(
    ("relative", "line"),
    [
        ("rlinf/core/rng.py", "import importlib; importlib.import_module('ui.colors')  # noqa"),
        ("ui/text.py", "__import__('app')  # noqa"),
        ("app.py", "import bench.curves  # noqa"),
        ("app.py", "from tests import conftest  # noqa"),
    ],
    ids=["importlib in core", "__import__ in ui", "app imports bench", "app imports tests"],
)
def test_a_planted_violation_breaks_the_ast_rules(copy: Path, relative: str, line: str):
    assert rules_hold(copy) == []
    plant(copy, relative, line)
    assert rules_hold(copy) != []
