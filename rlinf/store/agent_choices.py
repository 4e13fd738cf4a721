"""Which stored agents a page offers, and how it names them: the browser's own runs first, by
label, then everyone else's under "shared runs" (the store is shared by every user of the
server), never by a bare run id."""

from __future__ import annotations

from collections.abc import Collection, Sequence

from rlinf.store.runstore import RunRecord

SHARED = "shared runs"


def agent_choices(records: Sequence[RunRecord], env: str, mine: Collection[str]) -> dict[str, str]:
    """Run id -> what the list shows, for the runs of ``env``: ``mine`` (this browser's run ids)
    first, each by its label, then the others as "shared runs · label"; a label two runs share
    gets its creation time so the two can be told apart."""
    runs = [r for r in records if r.env == env]
    runs.sort(key=lambda r: (r.run_id not in mine, r.label.lower(), r.created))
    labels = [r.label or r.algo for r in runs]
    out = {}
    for r, label in zip(runs, labels):
        if labels.count(label) > 1:
            label = f"{label} ({r.created:%d %b %H:%M:%S})"
        out[r.run_id] = label if r.run_id in mine else f"{SHARED} · {label}"
    return out
