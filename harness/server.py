"""One `streamlit run app.py` process on a free loopback port, polled healthy before use."""

from __future__ import annotations

import os
import socket
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
"""The checkout: app.py and .streamlit/config.toml sit here."""


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Server:
    """One `streamlit run app.py` process; restartable on the same port and run store. ``app``
    serves another copy of app.py (the benches' experiments on the page's layout)."""

    def __init__(
        self, db: Path, env: dict | None = None, *, as_user: bool = False, app: Path = ROOT / "app.py"
    ) -> None:
        self.db = db
        self.app = Path(app).resolve()
        self.as_user = as_user
        """Start it exactly as a user does: the project's .streamlit/config.toml in force,
        nothing overridden but the port (and headless)."""
        self.port = free_port()
        self.url = f"http://127.0.0.1:{self.port}"
        self.extra_env = env or {}
        self.proc: subprocess.Popen | None = None
        self.log = db.with_suffix(".log")

    def start(self, timeout: float = 60.0) -> Server:
        env = {**os.environ, "RLINF_DB": str(self.db), **self.extra_env}
        self.proc = subprocess.Popen(
            [
                sys.executable,
                "-m",
                "streamlit",
                "run",
                str(self.app),
                "--server.headless",
                "true",
                "--server.port",
                str(self.port),
                *([] if self.as_user else ["--server.address", "127.0.0.1", "--browser.gatherUsageStats", "false"]),
            ],
            cwd=self.app.parent,
            env=env,
            stdout=self.log.open("ab"),
            stderr=subprocess.STDOUT,
        )
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            try:
                with urllib.request.urlopen(f"{self.url}/_stcore/health", timeout=2) as r:
                    if r.status == 200:
                        return self
            except OSError:
                time.sleep(0.2)
            if self.proc.poll() is not None:
                raise RuntimeError(f"streamlit exited: {self.log.read_text()[-2000:]}")
        raise TimeoutError("streamlit did not become healthy")

    def stop(self) -> None:
        if self.proc is not None and self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(10)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
