"""A job's cancel flag (the kernel's uint8[1], settable from any thread) and the error it raises.

Every cancellable training takes ``cancel: np.ndarray | None`` (the shape ``train_chunk`` reads
inside its step loop); once ``cancel[0]`` is set the work raises Cancelled and keeps nothing.
"""

from __future__ import annotations

from typing import TypeVar

import numpy as np

T = TypeVar("T")


class Cancelled(RuntimeError):
    """The job's cancel flag was set: it stopped part-way; nothing it trained is kept."""


def check(cancel: np.ndarray | None) -> None:
    """Raise Cancelled if ``cancel[0]`` is set (None: never)."""
    if cancel is not None and cancel[0]:
        raise Cancelled("the job was cancelled")


def finished(chunk: T | None) -> T:
    """``chunk`` as a kernel call returned it; Cancelled if the kernel dropped it (None)."""
    if chunk is None:
        raise Cancelled("the job was cancelled")
    return chunk
