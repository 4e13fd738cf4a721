"""Buttons named for what they do and to which run, drawn as before.

Streamlit names an icon-only button by its icon ("pause icon", the same for every run) and has
no aria setting; ``help=`` is a tooltip, not a name. So the button gets its name as its label,
the icon as ``icon=`` (Streamlit hides that from screen readers), and the label is hidden from
the eye with the usual visually-hidden rule: all of it inside a row whose key starts with
``ROW``, its emphasised tail (``Continue *run*``) on a button whose key starts with ``TAIL``.
"""

from __future__ import annotations

import streamlit as st

from ui.text import plain

ROW = "oneline-"
"""Key prefix of a container whose buttons show their icons only."""
TAIL = "continue-"
"""Key prefix of a button that shows its first word only."""
_HIDDEN = (
    f'[class*="st-key-{ROW}"] button [data-testid="stMarkdownContainer"], [class*="st-key-{TAIL}"] button em'
    " { position: absolute !important; width: 1px; height: 1px; overflow: hidden;"
    " clip-path: inset(50%); white-space: nowrap; }"
)


def style() -> None:
    """The rule that hides the names from the eye (style only: it takes no space on the page)."""
    st.html(f"<style>{_HIDDEN}</style>")


def button(where, icon: str, name: str, **kwargs) -> bool:
    """``where.button`` showing ``icon`` and named ``name`` (user text: shown as typed)."""
    return where.button(plain(name), icon=icon, **kwargs)


def tail_button(where, text: str, tail: str, **kwargs) -> bool:
    """``where.button`` showing ``text`` and named ``text tail`` (its ``key`` starts with TAIL)."""
    return where.button(f"{text} *{plain(tail.strip() or '?')}*", **kwargs)


def popover(where, icon: str, name: str, **kwargs):
    """``where.popover`` showing ``icon`` and named ``name``."""
    return where.popover(plain(name), icon=icon, **kwargs)
