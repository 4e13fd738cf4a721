"""rlinf: tabular reinforcement learning seen as probabilistic inference.

Standard and soft (maximum-entropy) Q-learning, SARSA and Expected SARSA on gymnasium's
tabular worlds, compiled to fast kernels, with exact solvers to check them against.
The library never imports streamlit; the dashboard (app.py, pages/) sits on top of it.
"""

from rlinf.core import envs as _envs  # noqa: F401  (registers rlinf/... gymnasium ids)
from rlinf.core.config import ALGOS, ConfigError, TrainConfig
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
]
