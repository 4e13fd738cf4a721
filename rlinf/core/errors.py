"""The one base of every error a user's input can cause, so callers tell it from a bug.

The CLI turns a :class:`UserError` into one line on stderr and exit status 2; a page shows it as
one ``st.error`` line and keeps the user's runs. Anything else is a bug: it reaches the page's
section guard (a generic line, the traceback in the server's log) or the CLI's traceback.
"""

from __future__ import annotations


class UserError(Exception):
    """A mistake in what was asked (a value, a file, a name) or a limit reached; the message is one
    line that says what was wrong and what to do, and is shown as it is."""


class NotFound(UserError, KeyError):
    """A name that is not there (a run, a demonstration set): a KeyError whose text is the message
    itself (KeyError's own quotes it)."""

    def __str__(self) -> str:
        return str(self.args[0]) if self.args else ""


class BadValue(UserError, ValueError):
    """A value out of its range or not one of its choices, where no richer type applies (a solver's
    γ, a tie rule, a world edit); a ValueError too, for callers that caught that before."""
