"""The class: each browser may share its demonstrations; players, not episodes, are the units."""

from __future__ import annotations

import streamlit as st

from rlinf.core.mdp import compile_env
from rlinf.study.class_view import METHOD, class_verdict, combined, headline, players, table
from ui import demos, guard, identity, menu
from ui.text import plain

WORLD = "CliffWalking-v1"
"""The world the class plays (the Play page's deterministic cliff)."""

menu.page(__file__)
st.title("The class: is soft optimality a good model of how people play?")
st.caption(
    "Play some episodes on the Play page, then share them here. Each player who shares is one unit: the "
    "verdict counts players, not episodes. Sharing is anonymous (players are numbered in the order they "
    "shared) and can be undone at any time."
)
store, problem = demos.store()
shares = demos.class_shares()
owner = identity.browser_id()
if store is None or shares is None or owner is None:
    st.error(plain(problem or "this browser has no id yet: reload the page"))
else:
    with guard.section("Sharing"):
        mine = shares.shared(owner)
        want = st.checkbox("Share my demonstrations with the class (anonymous)", value=mine, key="class-share")
        if want != mine:
            shares.set(owner, want)
    with guard.section("The class"):
        owners = shares.owners()
        sets = [[store.get(r.demo_id)[1] for r in store.list_sets(o) if r.env == WORLD] for o in owners]
        kept = [(o, combined(s)) for o, s in zip(owners, sets, strict=True) if s]
        group = players(compile_env(WORLD), [d for _, d in kept])
        verdict = class_verdict(group)
        st.subheader(plain(headline(group, verdict, left_out=len(kept) - len(group))))
        rows = table(group)
        labels = {f"player {i + 1}": o for i, (o, _) in enumerate(kept)}
        rows["you"] = ["← you" if labels[p] == owner else "" for p in rows["player"]]
        st.dataframe(rows, hide_index=True, key="class-players")
        with st.expander("How this is measured"):
            st.caption(plain(METHOD))
            st.dataframe(
                {
                    "half of the class": [
                        f"players {b.seeds[0] + 1}–{b.seeds[-1] + 1}" for b in verdict.blocks if b.seeds
                    ],
                    "soft better": [b.wins for b in verdict.blocks if b.seeds],
                    "ε-greedy better": [b.losses for b in verdict.blocks if b.seeds],
                    "sign test p": [round(b.p, 4) for b in verdict.blocks if b.seeds],
                    "says": [b.word for b in verdict.blocks if b.seeds],
                },
                hide_index=True,
                key="class-halves",
            )
