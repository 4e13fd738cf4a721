"""``python -m rlinf`` and the ``rlinf`` command."""

from __future__ import annotations

import sys

from rlinf.core.settings import SettingError


def run() -> int:
    """The command line, with an unusable RLINF_* variable (read as the library is imported)
    reported in one line and exit status 2, like a bad flag."""
    try:
        from rlinf.cli import main
        from rlinf.core import settings

        settings.check()
    except SettingError as exc:
        print(f"rlinf: error: {exc}", file=sys.stderr)
        return 2
    return main()


if __name__ == "__main__":
    raise SystemExit(run())
