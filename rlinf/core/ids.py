"""What a run id and a run label may contain: ids are safe in a URL, a shell, a spreadsheet and a
terminal; labels are one printable line.

Run ids travel everywhere (CSV cells, ``?run=`` links, ``runs show ID``, file names), so they
are held to a small character set: 1 to :data:`MAX_RUN_ID` characters of ``A-Z a-z 0-9 . _ + -``,
starting with a letter or a digit. That refuses newlines, ANSI escapes, markdown and HTML, and
a leading ``= + - @`` that a spreadsheet would run as a formula. Every id rlinf makes itself
(``soft-b1e+06-CliffWalking-v1-s0x5-1a2b3c4d``) fits. The rule is enforced for ``--run-id``,
for imports and wherever a run is created in the run store.
"""

from __future__ import annotations

import re

from rlinf.core.errors import UserError

MAX_RUN_ID = 100
"""Longest run id accepted."""
MAX_LABEL = 200
"""Longest run label accepted."""
RUN_ID_RULE = f"1-{MAX_RUN_ID} characters from A-Z a-z 0-9 . _ + -, starting with a letter or digit"
"""The rule in words, for error messages and the README."""
_RUN_ID = re.compile(rf"[A-Za-z0-9][A-Za-z0-9._+-]{{0,{MAX_RUN_ID - 1}}}")


class IdError(UserError, ValueError):
    """A run id or label that breaks the rules; the message is one line."""


def shown(text: str, limit: int = 40) -> str:
    """``text`` cut to ``limit`` characters with control characters escaped: safe in one line."""
    escaped = text[:limit].encode("unicode_escape").decode("ascii").replace("'", "\\'")
    return f"'{escaped}'" + ("…" if len(text) > limit else "")


def is_run_id(text: object) -> bool:
    """Whether ``text`` is a run id by the rule (no exception: for filtering URL parameters)."""
    return isinstance(text, str) and _RUN_ID.fullmatch(text) is not None


def check_run_id(text: object) -> str:
    """``text`` if it is a valid run id, else IdError saying the rule."""
    if not is_run_id(text):
        value = text if isinstance(text, str) else repr(text)
        raise IdError(f"run id {shown(value)} is not a plain name: use {RUN_ID_RULE}")
    return text  # type: ignore[return-value]


def check_label(text: str) -> str:
    """``text`` stripped if it is one printable line of at most MAX_LABEL characters."""
    label = text.strip()
    if len(label) > MAX_LABEL or not label.isprintable():
        raise IdError(f"a label must be one line of at most {MAX_LABEL} printable characters, got {shown(label)}")
    return label


def file_stem(run_ids: list[str]) -> str:
    """A download's name after its runs: the run id for one, the first id and how many more for
    several (ids are safe in a file name; ``+`` stays, a browser keeps it)."""
    if not run_ids:
        return "no-runs"
    return run_ids[0] if len(run_ids) == 1 else f"{run_ids[0]}-and-{len(run_ids) - 1}-more"
