"""Speed work must not change a result: the CSVs (and Parquet files) of ``train``, ``sweep``,
``goals`` and ``finetune`` for fixed seeds are compared with the files kept in tests/golden/.

The promise (docs/reproducibility.md): on one machine the same command writes the same bytes;
on another x86-64 CPU, every integer, boolean and text value is the same and every float agrees
within ``RTOL`` (plus ``ATOL`` near zero). Only floats may differ because numpy's SIMD exp/log,
glibc's FMA variants of exp/log and the BLAS kernels are picked for the CPU at run time and can
change the last bit; an episode's actions never depend on such a bit in these cases (a sampled
action flips only when a uniform draw lands within a rounding error of a boundary).
``test_the_promise_holds_on_another_cpu_target`` re-runs every case in a process that turns
those CPU-specific paths off (numba's generic target, numpy's baseline SIMD, glibc without
FMA/AVX2), so the tolerance is measured here, not assumed.

Together the cases cover every algorithm, soft Q at β 0.1 (episodes cut at the step cap),
1 and 10, the as-printed mode, the slippery cliff and FrozenLake, several seeds from a
non-zero first seed, many seeds (several training blocks; a Parquet file of two row groups),
the Q-table output, chunk boundaries (300 episodes = 6 chunks), a sweep with its exact
columns, goals with its per-seed file and finetune.

A deliberate change of results rewrites the reference with
``.venv/bin/python tests/core/test_golden_outputs.py --write`` (and says why in its commit).
"""

from __future__ import annotations

import contextlib
import gzip
import io
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from rlinf.cli import main as cli_main

GOLDEN = Path(__file__).with_name("golden")
RTOL = 1e-9
"""Relative tolerance for floats across CPUs (measured differences are at most about 1e-12)."""
ATOL = 1e-12
"""Absolute tolerance for floats near zero (probabilities of about 1e-17, say)."""

TRAIN = "train --episodes 300 --seeds 3 --seed 7"
CASES: dict[str, str] = {
    "train-q": f"{TRAIN} --algo q --out {{d}}/e.csv --q-out {{d}}/q.csv",
    "train-sarsa": f"{TRAIN} --algo sarsa --out {{d}}/e.csv --q-out {{d}}/q.csv",
    "train-expected-sarsa": f"{TRAIN} --algo expected_sarsa --out {{d}}/e.csv",
    "train-soft-beta1": f"{TRAIN} --algo soft --beta 1 --out {{d}}/e.csv --q-out {{d}}/q.csv",
    "train-soft-beta10": f"{TRAIN} --algo soft --beta 10 --out {{d}}/e.csv --q-out {{d}}/q.csv",
    "train-soft-beta0.1-capped": f"{TRAIN} --algo soft --beta 0.1 --max-steps 2000 --out {{d}}/e.csv",
    "train-q-as-printed": f"{TRAIN} --algo q --as-printed --out {{d}}/e.csv --q-out {{d}}/q.csv",
    "train-soft-as-printed": f"{TRAIN} --algo soft --as-printed --out {{d}}/e.csv --q-out {{d}}/q.csv",
    "train-slippery-q": f"{TRAIN} --env CliffWalkingSlippery-v1 --algo q --out {{d}}/e.csv",
    "train-slippery-soft-beta10": (
        f"{TRAIN} --env CliffWalkingSlippery-v1 --algo soft --beta 10 --out {{d}}/e.csv --q-out {{d}}/q.csv"
    ),
    "train-frozenlake-expected-sarsa": f"{TRAIN} --env FrozenLake-v1 --algo expected_sarsa --out {{d}}/e.csv",
    "train-q-parquet": f"{TRAIN} --algo q --out {{d}}/e.parquet --q-out {{d}}/q.parquet",
    "train-q-parquet-two-tables": "train --algo q --seeds 130 --episodes 400 --out {d}/e.parquet",
    "train-soft-many-blocks": "train --algo soft --beta 10 --seeds 40 --episodes 200 --out {d}/e.csv --q-out {d}/q.csv",
    "sweep": "sweep --betas 0.1,1,10 --seeds 2 --episodes 200 --out {d}/s.csv",
    "sweep-as-printed": "sweep --betas 1,10 --seeds 2 --episodes 150 --as-printed --out {d}/s.csv",
    "goals": "goals --out {d}/g.csv --seeds-out {d}/gs.csv",
    "goals-split-perturbed": (
        "goals --seeds 3 --episodes 200 --rollouts 20 --hard-policy split --perturb 1e-6 "
        "--out {d}/g.csv --seeds-out {d}/gs.csv"
    ),
    "finetune": "finetune --seeds 2 --pretrain 150 --episodes 60 --out {d}/f.csv",
    "finetune-all": "finetune --goal all --seeds 2 --pretrain 100 --episodes 40 --out {d}/f.csv",
}
"""Each case's command line; ``{d}`` is its scratch directory."""

FOREIGN_CPU = {
    "NUMBA_CPU_NAME": "generic",
    "NUMBA_CPU_FEATURES": "",
    "GLIBC_TUNABLES": "glibc.cpu.hwcaps=-AVX2,-FMA,-AVX512F",
    "OPENBLAS_CORETYPE": "Prescott",
}
"""A process that takes the paths an older x86-64 CPU would: numba compiles for the generic
target, glibc's libm and OpenBLAS pick their plain SSE2 kernels (numpy's SIMD is turned off by
``_numpy_without_simd``)."""


def run_case(name: str, workdir: Path) -> dict[str, bytes]:
    """Run one case in ``workdir``; the bytes of every file it wrote, by file name."""
    workdir.mkdir(parents=True, exist_ok=True)
    argv = [a.format(d=workdir) for a in CASES[name].split()]
    with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
        code = cli_main(argv)
    assert code in (0, None), f"{name}: exit {code}"
    return {p.name: p.read_bytes() for p in sorted(workdir.iterdir())}


def reference(name: str) -> dict[str, bytes]:
    """The kept files of a case (CSV kept gzipped, Parquet as written)."""
    kept = {}
    for path in sorted((GOLDEN / name).iterdir()):
        data = path.read_bytes()
        kept[path.name.removesuffix(".gz")] = gzip.decompress(data) if path.suffix == ".gz" else data
    return kept


def read_table(name: str, data: bytes) -> pd.DataFrame:
    if name.endswith(".parquet"):
        return pd.read_parquet(io.BytesIO(data))
    return pd.read_csv(io.BytesIO(data), keep_default_na=False, na_values=[""])


def differences(name: str, expected: bytes, actual: bytes) -> list[str]:
    """What breaks the promise between two versions of one output file (empty when it holds)."""
    if expected == actual:
        return []
    want, got = read_table(name, expected), read_table(name, actual)
    if list(want.columns) != list(got.columns) or len(want) != len(got):
        return [f"{name}: columns {list(got.columns)} x {len(got)} rows, expected {list(want.columns)} x {len(want)}"]
    wrong = []
    for column in want.columns:
        a, b = want[column].to_numpy(), got[column].to_numpy()
        if a.dtype.kind == "f" and b.dtype.kind == "f":
            bad = ~np.isclose(a, b, rtol=RTOL, atol=ATOL, equal_nan=True)
        else:
            bad = a != b
        if bad.any():
            row = int(np.argmax(bad))
            wrong.append(f"{name}[{column}]: {int(bad.sum())} rows differ, first row {row}: {b[row]!r} != {a[row]!r}")
    return wrong


def check_case(name: str, workdir: Path) -> list[str]:
    expected, actual = reference(name), run_case(name, workdir)
    if sorted(expected) != sorted(actual):
        return [f"{name}: wrote {sorted(actual)}, expected {sorted(expected)}"]
    return [line for file in expected for line in differences(file, expected[file], actual[file])]


@pytest.mark.parametrize("name", list(CASES))
def test_outputs_agree_with_the_reference(name, tmp_path, db):
    assert check_case(name, tmp_path / name) == []


@pytest.mark.parametrize("name", ["train-soft-many-blocks", "finetune-all"])
def test_the_same_command_writes_the_same_bytes_on_one_machine(name, tmp_path, db):
    """Threads, training blocks and the kernel pool never change a bit on one machine."""
    assert run_case(name, tmp_path / "a") == run_case(name, tmp_path / "b")


def test_the_comparison_fails_on_a_changed_integer_and_on_a_float_beyond_the_tolerance():
    csv = b"seed,return,entropy\n1,-13.0,0.5\n"
    assert differences("e.csv", csv, b"seed,return,entropy\n1,-13.0,0.5000000000001\n") == []
    assert differences("e.csv", csv, b"seed,return,entropy\n2,-13.0,0.5\n") != []
    assert differences("e.csv", csv, b"seed,return,entropy\n1,-13.0,0.5000001\n") != []


def _numpy_without_simd() -> str:
    """numpy's dispatched SIMD targets this CPU has, to turn off (numpy refuses unknown ones)."""
    from numpy._core._multiarray_umath import __cpu_dispatch__, __cpu_features__

    return " ".join(name for name in __cpu_dispatch__ if __cpu_features__.get(name))


@pytest.mark.slow  # every case again, in a process that compiles the kernels for another target
def test_the_promise_holds_on_another_cpu_target(tmp_path):
    env = {**os.environ, **FOREIGN_CPU, "NUMBA_CACHE_DIR": str(tmp_path / "numba"), "RLINF_DB": str(tmp_path / "db")}
    if simd := _numpy_without_simd():
        env["NPY_DISABLE_CPU_FEATURES"] = simd
    code = (
        "import sys; from pathlib import Path; import numba\n"
        "assert numba.config.CPU_NAME == 'generic', numba.config.CPU_NAME\n"
        "from tests.core.test_golden_outputs import CASES, check_case\n"
        "wrong = [w for n in CASES for w in check_case(n, Path(sys.argv[1]) / n)]\n"
        "print('\\n'.join(wrong)); sys.exit(1 if wrong else 0)\n"
    )
    root = Path(__file__).resolve().parents[2]
    done = subprocess.run(
        [sys.executable, "-c", code, str(tmp_path / "out")],
        cwd=root,
        env=env,
        capture_output=True,
        text=True,
        timeout=900,
    )
    assert done.returncode == 0, done.stdout + done.stderr[-2000:]
    assert done.stdout == "\n"  # no difference listed


def write_reference() -> None:
    """Rewrite tests/golden/ from this machine's outputs (a deliberate change of results)."""
    import tempfile

    shutil.rmtree(GOLDEN, ignore_errors=True)
    with tempfile.TemporaryDirectory() as tmp:
        os.environ["RLINF_DB"] = str(Path(tmp) / "runs.sqlite")
        for name in CASES:
            (GOLDEN / name).mkdir(parents=True)
            for file, data in run_case(name, Path(tmp) / name).items():
                if file.endswith(".parquet"):
                    (GOLDEN / name / file).write_bytes(data)
                else:
                    (GOLDEN / name / f"{file}.gz").write_bytes(gzip.compress(data, compresslevel=9, mtime=0))
    print(f"wrote {len(CASES)} cases to {GOLDEN}")


if __name__ == "__main__" and sys.argv[1:] == ["--write"]:
    write_reference()
