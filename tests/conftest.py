"""Shared pytest fixtures. Put fixtures several test files use here, at the top; keep it small."""

from __future__ import annotations

from pathlib import Path

import pytest
from streamlit.testing.v1 import AppTest

from rlinf.core.mdp import TabularMDP, compile_env


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    """Every test on a local Ray cluster (the ``ray_session`` fixture: seconds of start-up) is
    marked ``slow``, so README's fast loop (``-m "not browser and not load and not slow"``) skips it."""
    for item in items:
        if "ray_session" in getattr(item, "fixturenames", ()):
            item.add_marker(pytest.mark.slow)


@pytest.fixture(autouse=True)
def no_run_outlives_its_test():
    """Stop every live run a test left training (a page test's Start of 100,000 episodes on the
    dashboard's manager would train on for minutes): the next test in this worker counts threads
    and cores without another test's runs in them."""
    yield
    from rlinf.live.manager import _MANAGERS

    for manager in list(_MANAGERS):
        manager.stop_all(timeout=10.0)


@pytest.fixture(scope="module")
def ray_session():
    """A local Ray with 2 worker CPUs on loopback, for one test module (tests/study, tests/deep)."""
    with pytest.MonkeyPatch.context() as patch:
        patch.setenv("RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER", "0")  # this node's address: 127.0.0.1
        import ray

        ray.init(address="local", num_cpus=2, include_dashboard=False, log_to_driver=False)
        yield ray
        ray.shutdown()


# -- shared fixtures: compiled models (read-only; compile_env is cheap but needn't repeat) --


@pytest.fixture(scope="session")
def cliff_mdp() -> TabularMDP:
    """gymnasium's CliffWalking-v1, compiled."""
    return compile_env("CliffWalking-v1")


@pytest.fixture(scope="session")
def slippery_mdp() -> TabularMDP:
    """gymnasium's CliffWalkingSlippery-v1, compiled."""
    return compile_env("CliffWalkingSlippery-v1")


# -- shared fixtures: a private run store and the dashboard headless --

APP = str(Path(__file__).resolve().parents[1] / "app.py")


@pytest.fixture
def db(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """A private run store (RLINF_DB) so no test touches the user's runs."""
    path = tmp_path / "runs.sqlite"
    monkeypatch.setenv("RLINF_DB", str(path))
    return path


@pytest.fixture
def open_page(db: Path):
    """Open one page of app.py in AppTest (through st.navigation), with a private store."""

    def open_(page: str, timeout: float = 120) -> AppTest:
        at = AppTest.from_file(APP, default_timeout=timeout)
        at.run()
        at.switch_page(page)
        at.run()
        assert not at.exception, [e.message for e in at.exception]
        return at

    return open_


@pytest.fixture
def captions():
    """All st.caption text of a page, for checking the numbers it states."""
    return lambda at: "\n".join(c.value for c in at.caption)
