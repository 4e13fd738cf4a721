"""The layering of rlinf, kept by a test: arrows point down, the library never imports streamlit.

    core   config, rng, mdp, envs, policy, algorithms, history, exact, training, ...
    study  the study's experiments (sweep, inference, goals, fine-tuning, presets, Ray)
    store  the CSV/Parquet contract, the SQLite run store, the run library
    viz    stats and plotly figure builders
    top    live (background runs for the dashboard), cli, cli_flags and cli_robust, bench, bench_c and
           bench_targets, dp_learner, dp_captions

A layer may import itself and the layers listed as allowed below, nothing else of rlinf.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

RLINF = Path(__file__).resolve().parents[1] / "rlinf"
ALLOWED = {
    "core": {"core"},
    "study": {"core", "study"},
    "store": {"core", "store"},
    "viz": {"core", "viz"},
}
FORBIDDEN_THIRD_PARTY = {
    "core": {"plotly", "sqlite3", "platformdirs", "ray", "pandas", "pyarrow"},
    "study": {"plotly", "sqlite3", "platformdirs"},
    "store": {"plotly", "ray"},
    "viz": {"sqlite3", "platformdirs", "ray"},
}


def modules() -> list[Path]:
    return sorted(p for p in RLINF.rglob("*.py") if "__pycache__" not in p.parts)


def layer_of(path: Path) -> str:
    rel = path.relative_to(RLINF).parts
    return rel[0] if len(rel) > 1 else "top"


def imports(path: Path) -> set[str]:
    """Every module name ``path`` imports (absolute; relative imports resolved)."""
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            found |= {alias.name for alias in node.names}
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                package = ".".join(("rlinf",) + path.relative_to(RLINF).parts[: -node.level])
                base = f"{package}.{base}" if base else package
            found.add(base)
            found |= {f"{base}.{alias.name}" for alias in node.names}
    return found


@pytest.mark.parametrize("path", modules(), ids=lambda p: str(p.relative_to(RLINF)))
def test_imports_point_down(path: Path):
    mine = imports(path)
    assert not {m for m in mine if m.split(".")[0] == "streamlit"}, "the library never imports streamlit"
    layer = layer_of(path)
    if layer == "top":
        return
    inner = {m.split(".")[1] for m in mine if m.startswith("rlinf.") and m.count(".") >= 1}
    top = (
        "live",
        "cli",
        "cli_demos",
        "cli_flags",
        "cli_robust",
        "bench",
        "bench_c",
        "bench_targets",
        "dp_learner",
        "dp_captions",
    )
    layers = {name for name in inner if name in ALLOWED or name in top}
    assert layers <= ALLOWED[layer], f"{layer} imports {sorted(layers - ALLOWED[layer])}"
    third = {m.split(".")[0] for m in mine} & FORBIDDEN_THIRD_PARTY[layer]
    assert not third, f"{layer} imports {sorted(third)}"


def test_every_module_sits_in_a_layer():
    top = sorted(p.stem for p in RLINF.glob("*.py"))
    assert top == [
        *("__init__", "__main__", "bench", "bench_c", "bench_targets", "cli", "cli_demos", "cli_flags"),
        *("cli_robust", "dp_captions", "dp_learner", "live"),
    ]
