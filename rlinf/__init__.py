"""rlinf: tabular reinforcement learning seen as probabilistic inference.

Standard and soft (maximum-entropy) Q-learning, SARSA and Expected SARSA on gymnasium's
tabular worlds, compiled to fast kernels, with exact solvers to check them against.
The library never imports streamlit; the dashboard (app.py, pages/) sits on top of it.
"""

from rlinf.core import envs as _envs  # noqa: F401  (registers rlinf/... gymnasium ids)
from rlinf.core.mdp import EnvError, GridGeometry, TabularMDP, compile_env, make_env

__all__ = [
    "ALGOS",
    "ConfigError",
    "EnvError",
    "GridGeometry",
    "TabularMDP",
    "TrainConfig",
    "compile_env",
    "make_env",
    "solve",
    "train",
]


def __getattr__(name: str):
    """The configuration's names on first use: rlinf.core.config reads RLINF_* limits as it is
    imported, and ``python -m rlinf`` reports an unusable one in one line (exit 2), which it can
    only do if importing the package itself has not read them yet."""
    if name in ("ALGOS", "ConfigError", "TrainConfig"):
        from rlinf.core import config

        return getattr(config, name)
    if name in ("train", "solve"):  # the notebook API (rlinf.notebook): numba, plotly, pandas load on use
        from rlinf import notebook

        return getattr(notebook, name)
    raise AttributeError(f"module 'rlinf' has no attribute {name!r}")
