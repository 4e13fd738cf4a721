"""``python -m rlinf ARGS`` run inside the test's process: the same exit status, stdout and stderr
as the subprocess gives, without a second of imports per call.

What a real process would also print is kept: argparse's exit status, and warnings shown the way
Python shows them by default (pytest would otherwise record them and keep them off stderr).
The tests of the command line as a process (the entry point, argv bytes, RLINF_* variables read
at start-up) still start one: tests/cli/test_cli.py::test_*_as_a_process, tests/core/test_settings.py.
"""

from __future__ import annotations

import contextlib
import io
import os
import subprocess
import warnings
from pathlib import Path

from rlinf.cli import main

HIDDEN_BY_DEFAULT = (DeprecationWarning, PendingDeprecationWarning, ImportWarning, ResourceWarning)
"""The categories Python's default warning filters ignore outside ``__main__``."""


def rlinf(cwd: str | os.PathLike, *args: str | bytes) -> subprocess.CompletedProcess:
    """What ``subprocess.run([python, "-m", "rlinf", *args], cwd=cwd, capture_output=True,
    text=True)`` returns, from :func:`rlinf.cli.main` called here (bytes are decoded as Python
    decodes argv)."""
    argv = [os.fsdecode(a) for a in args]
    out, err = io.StringIO(), io.StringIO()
    before = Path.cwd()
    os.chdir(cwd)
    try:
        with (
            contextlib.redirect_stdout(out),
            contextlib.redirect_stderr(err),
            warnings.catch_warnings(record=True) as shown,
        ):
            warnings.resetwarnings()
            for category in HIDDEN_BY_DEFAULT:
                warnings.simplefilter("ignore", category)
            try:
                code = main(argv)
            except SystemExit as exc:  # argparse: --help and its own errors
                code = exc.code
                if not isinstance(code, int | None):  # what Python does with a message as the status
                    print(code, file=err)
                    code = 1
    finally:
        os.chdir(before)
    for w in shown:
        err.write(warnings.formatwarning(w.message, w.category, w.filename, w.lineno, w.line))
    return subprocess.CompletedProcess(["python", "-m", "rlinf", *argv], code or 0, out.getvalue(), err.getvalue())
