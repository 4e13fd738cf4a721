"""A child python whose file permissions hold even when the tests run as root (root ignores a
read-only file's mode unless its capability to is dropped before the child starts)."""

from __future__ import annotations

import ctypes
import ctypes.util
import os
import subprocess
import sys
import textwrap

import pytest

NOT_ENFORCED = 77
"""The child's exit status when it finds that permissions are not enforced for this user."""


def run_unprivileged(code: str, *args: str, env: dict[str, str]) -> subprocess.CompletedProcess:
    """``python -c code args``, finished. Fails the test where root's override cannot be dropped or
    the child finds permissions not enforced (NOT_ENFORCED): a read-only store that cannot be made
    here is a test that did not run, never a skip; and fails it on any other non-zero exit."""
    preexec = _drop_root_override if os.geteuid() == 0 else None
    try:
        argv = [sys.executable, "-c", textwrap.dedent(code), *args]
        proc = subprocess.run(argv, env=env, capture_output=True, text=True, timeout=120, preexec_fn=preexec)
    except subprocess.SubprocessError as exc:
        pytest.fail(f"cannot drop root's permission override here: {exc}")
    if proc.returncode == NOT_ENFORCED:
        pytest.fail("file permissions are not enforced for this user: the read-only store cannot be tested")
    assert proc.returncode == 0, proc.stderr
    return proc


def _drop_root_override() -> None:
    """In a root child before exec: drop the capabilities that let root ignore permission bits."""
    libc = ctypes.CDLL(ctypes.util.find_library("c"), use_errno=True)
    for cap in (1, 2):  # CAP_DAC_OVERRIDE, CAP_DAC_READ_SEARCH
        if libc.prctl(24, cap, 0, 0, 0) != 0:  # PR_CAPBSET_DROP
            raise OSError(ctypes.get_errno(), "PR_CAPBSET_DROP")
