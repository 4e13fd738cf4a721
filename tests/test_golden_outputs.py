"""Speed work must not change a single result: the CSVs (and one Parquet file) of ``train``,
``sweep``, ``goals`` and ``finetune`` for fixed seeds are compared, by sha256, with the files
the code wrote before the kernels and writers were optimised (tests/golden/hashes.json).

Together the cases cover every algorithm, soft Q at β 0.1 (episodes cut at the step cap),
1 and 10, the as-printed mode, the slippery cliff and FrozenLake, several seeds from a
non-zero first seed, many seeds (several training blocks; a Parquet file of two row groups),
the Q-table output, chunk boundaries (300 episodes = 6 chunks), a sweep with its exact
columns, goals with its per-seed file and finetune.

A deliberate change of results regenerates the file with
``.venv/bin/python tests/test_golden_outputs.py --write`` (and says why in its commit).
"""

from __future__ import annotations

import contextlib
import hashlib
import io
import json
import sys
from pathlib import Path

import pytest

from rlinf.cli import main as cli_main

HASHES = Path(__file__).with_name("golden") / "hashes.json"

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


def run_case(name: str, workdir: Path) -> dict[str, str]:
    """Run one case in ``workdir``; the sha256 of every file it wrote, by file name."""
    workdir.mkdir(parents=True, exist_ok=True)
    argv = [a.format(d=workdir) for a in CASES[name].split()]
    with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
        code = cli_main(argv)
    assert code in (0, None), f"{name}: exit {code}"
    return {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in sorted(workdir.iterdir())}


@pytest.mark.parametrize("name", list(CASES))
def test_outputs_are_byte_identical_to_the_reference(name, tmp_path, db):
    expected = json.loads(HASHES.read_text())[name]
    assert run_case(name, tmp_path / name) == expected


if __name__ == "__main__" and sys.argv[1:] == ["--write"]:
    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        hashes = {name: run_case(name, Path(tmp) / name) for name in CASES}
    HASHES.write_text(json.dumps(hashes, indent=1) + "\n")
    print(f"wrote {len(hashes)} cases to {HASHES}")
