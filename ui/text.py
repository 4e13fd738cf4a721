"""User text (run labels, run ids, file names, error messages quoting them) shown as typed.

``st.success``, ``st.error``, ``st.warning``, ``st.caption`` and ``st.markdown`` render markdown:
a label ``![i](http://host/x.png)`` would make every viewer's browser fetch that URL, and
backticks, ``:red[...]``, ``:material/...:`` or ``$...$`` would change the page. Pass user text
through :func:`plain` before it reaches them (or show it with ``st.text`` / ``st.code``).
"""

from __future__ import annotations

import re

_ANYWHERE = re.compile(r"([\\`*_\[\]()<>#!|~${}]|:(?=[A-Za-z/]))")
"""Characters that start markdown anywhere in a line (emphasis, code, links, images, HTML,
LaTeX, Streamlit's :color[...] / :material/...: directives, autolinks)."""
_LEADING = re.compile(r"^(\s*(?:\d+)?)([-+=>.)])")
"""A list, quote or heading marker at the start of the text."""


def plain(text: object) -> str:
    """``text`` on one line with every markdown-active character backslash-escaped: it renders
    exactly as typed (plain prose such as "not a number: give 0.1,1" passes unchanged)."""
    line = " ".join(str(text).splitlines())
    return _LEADING.sub(r"\1\\\2", _ANYWHERE.sub(r"\\\1", line))
