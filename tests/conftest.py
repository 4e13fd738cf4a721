"""Shared pytest fixtures. Put fixtures several test files use here, at the top; keep it small."""

from __future__ import annotations

import pytest

from rlinf.mdp import TabularMDP, compile_env

# -- shared fixtures: compiled models (read-only; compile_env is cheap but needn't repeat) --


@pytest.fixture(scope="session")
def cliff_mdp() -> TabularMDP:
    """gymnasium's CliffWalking-v1, compiled."""
    return compile_env("CliffWalking-v1")


@pytest.fixture(scope="session")
def slippery_mdp() -> TabularMDP:
    """gymnasium's CliffWalkingSlippery-v1, compiled."""
    return compile_env("CliffWalkingSlippery-v1")
