"""A class on one server, in small: the quick load test as a regression guard (issue 11).

Six browserless sessions (Streamlit's own websocket protocol, bench/_wsclient.py) each train two
throttled runs for 20 s on a real server. The full figures and targets are `bench/loadtest.py`'s
(docs/load.md); this guard only catches the failures that matter most: a session that stops
getting refreshes (the page going silent under load), an error, a lost run. Its refresh bound is
generous on purpose (4× the target), so a slow CI machine passes and a page that falls silent
does not.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
GENEROUS_P95_S = 6.0


@pytest.mark.load
def test_six_sessions_keep_getting_refreshes_and_lose_nothing(tmp_path: Path):
    out = tmp_path / "load.json"
    cmd = [sys.executable, "-m", "bench.loadtest", "--sessions", "6", "--duration", "20", "--clients", "ws"]
    proc = subprocess.run([*cmd, "--json", str(out)], cwd=ROOT, capture_output=True, text=True, timeout=400)
    assert out.exists(), proc.stdout[-3000:] + proc.stderr[-3000:]
    verdict = json.loads(out.read_text())
    report = proc.stdout[-3000:]
    assert verdict["errors"] == 0 and verdict["lost"] == 0, report
    assert len(verdict["refreshes_per_session"]) == 6 and min(verdict["refreshes_per_session"]) >= 5, report
    assert verdict["p95_refresh_s"] <= GENEROUS_P95_S, report
