"""The notebook API: ``rlinf.train(...)`` and ``rlinf.solve(...)``, results as DataFrames and figures."""

from rlinf.notebook.api import solve, train

__all__ = ["solve", "train"]
