"""Whether the ``deep`` extra is installed, asked without importing JAX (which takes seconds)."""

from __future__ import annotations

import importlib.util

INSTALL_HINT = "the deep learners need JAX: pip install '.[deep]' (or pip install 'rlinf[deep]')"
"""The one line the deep commands and page show when JAX, optax or equinox is missing."""
_NEEDED = ("jax", "optax", "equinox")


def missing() -> list[str]:
    """The deep extra's packages that cannot be found here (empty: all present)."""
    out = []
    for name in _NEEDED:
        try:
            found = importlib.util.find_spec(name) is not None
        except (ImportError, ValueError):  # a broken or blocked install
            found = False
        if not found:
            out.append(name)
    return out


class JaxMissing(RuntimeError):
    """Raised by :func:`require_jax`; its message is :data:`INSTALL_HINT`."""


def require_jax() -> None:
    """Raise :class:`JaxMissing` (one line: how to install the extra) unless JAX, optax and equinox import."""
    if missing():
        raise JaxMissing(INSTALL_HINT)
