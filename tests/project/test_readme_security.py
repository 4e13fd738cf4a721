"""README's security section states the lab set-up, and every name it gives is real: the
variables the code reads, the secure cookie's name, the operator's stop command."""

from __future__ import annotations

import re
from pathlib import Path

from rlinf.cli import main
from ui.identity import COOKIE, SECURE_COOKIE

ROOT = Path(__file__).resolve().parents[2]
CODE = "\n".join(p.read_text() for d in ("rlinf", "ui") for p in (ROOT / d).rglob("*.py"))


def section() -> str:
    text = (ROOT / "README.md").read_text()
    assert "## Serving a class (security)" in text, "README has no security section"
    return text.split("## Serving a class (security)", 1)[1].split("\n## ", 1)[0]


def test_readme_states_the_lab_set_up_in_a_short_section() -> None:
    body = section()
    assert len(body.strip().splitlines()) <= 12  # short: the reference is docs/class-server.md
    for words in ("its own host name", "TLS proxy", "per client", "address", "403", "docs/class-server.md"):
        assert words in body, words
    assert SECURE_COOKIE in body and COOKIE in SECURE_COOKIE


def test_every_name_the_section_gives_exists(capsys) -> None:
    body = section()
    variables = set(re.findall(r"RLINF_[A-Z_]+", body))
    assert variables >= {"RLINF_TRUSTED_PROXY", "RLINF_PUBLIC_ORIGIN"}
    for name in variables:
        assert f'"{name}"' in CODE, f"README names {name}, which nothing reads"
    assert "rlinf runs stop --all" in body
    try:
        main(["runs", "stop", "--help"])
    except SystemExit as exc:
        assert exc.code == 0
    assert "--all" in capsys.readouterr().out
