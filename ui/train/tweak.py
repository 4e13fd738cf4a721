"""Tweak a running run: β, ε, α and speed, filled with the run's values; Apply sends only what
the user changed (rlinf.live.LiveRun.apply_tweak decides what differs and says what it sent)."""

from __future__ import annotations

import streamlit as st

from rlinf.core.config import PARAMS, RANGES
from rlinf.core.errors import UserError
from rlinf.core.labels import PARAM_SYMBOLS
from rlinf.live import ACTIVE, LiveRun
from ui import number_fields, state
from ui.text import plain
from ui.train.form import SPEEDS, throttle
from ui.train.tools import pick

TWEAK_FIELDS = ("beta", "epsilon", "alpha", "speed")
RANGES_OF = {"beta": PARAMS["beta"].range, "epsilon": PARAMS["eps_start"].range, "alpha": PARAMS["alpha"].range}
"""What each number field allows (ε, constant from now, as the schedule's ends)."""


def field_key(run_id: str, name: str) -> str:
    return f"tweak-{name}-{run_id}"


def speed_value(throttle: float | None) -> int | float | str:
    """A run's throttle as the speed pickers spell it (50.0 is 50: pickers match by text)."""
    if throttle is None:
        return "max"
    return int(throttle) if float(throttle).is_integer() else throttle


def shown_values(live: LiveRun) -> dict:
    """The run's values now, as the tweak fields spell them."""
    return {**live.tweak_values(), "speed": speed_value(live.throttle)}


def edited(run_id: str) -> set[str]:
    """The fields the user changed since they were last filled, per run."""
    return st.session_state.setdefault("tweak-touched", {}).setdefault(run_id, set())


def filled(run_id: str) -> dict:
    """The values the tweak fields were last filled with, per run."""
    return st.session_state.setdefault("tweak-shown", {}).setdefault(run_id, {})


def tweak(lives: list[LiveRun], names: dict[str, str]) -> None:
    """Change β, ε, α or the speed of a running run. The fields are filled with the run's values
    when the panel first shows the run and after every change applied to it (not on every page
    run: a field re-filled while the browser still held its older value would look edited), the
    live values are written above them, and Apply sends only what the user changed."""
    if not lives:
        st.info("Only runs this session started can be tweaked; the others here are read-only.")
        return
    live = pick(lives, "tweak-run", names)
    snap = live.snapshot()
    now, changed, fill = shown_values(live), edited(live.run_id), filled(live.run_id)
    revision = (len(snap.events), live.throttle)
    if fill.get("revision") != revision:
        for name in TWEAK_FIELDS:
            if name not in changed:
                st.session_state[field_key(live.run_id, name)] = fill[name] = now[name]
        fill["revision"] = revision
    beta_now = f"β {now['beta']:g} · " if snap.config.uses_beta else ""
    st.caption(  # drawn by this page run, not refreshed each second (the run's live line is): say when
        f"At episode {snap.episodes_done} (when this panel was drawn): {beta_now}ε {now['epsilon']:g} · "
        f"α {now['alpha']:g} · speed {now['speed']} episodes/s"
    )
    speeds = SPEEDS if now["speed"] in SPEEDS else tuple(sorted({*SPEEDS[:-1], now["speed"]})) + ("max",)

    def mark(name: str):
        def touch() -> None:
            changed.add(name)
            st.session_state.get("tweak-result", {}).pop(live.run_id, None)  # it no longer describes the form

        return touch

    c1, c2, c3, c4 = st.columns(4)
    c1.number_input(
        "β",
        value=None,
        key=field_key(live.run_id, "beta"),
        format="%g",
        step=1.0,
        on_change=mark("beta"),
        disabled=not snap.config.uses_beta,
        help=f"Allowed: {RANGES['beta']}",
    )
    c2.number_input(
        "ε (constant from now)",
        value=None,
        key=field_key(live.run_id, "epsilon"),
        format="%g",
        step=0.01,
        on_change=mark("epsilon"),
        help=f"Allowed: {RANGES['epsilon']}; ends the schedule",
    )
    c3.number_input(
        "α",
        value=None,
        key=field_key(live.run_id, "alpha"),
        format="%g",
        step=0.05,
        on_change=mark("alpha"),
        help=f"Allowed: {RANGES['alpha']}",
    )
    c4.select_slider("Speed (episodes/s)", speeds, key=field_key(live.run_id, "speed"), on_change=mark("speed"))
    problems = field_errors(live.run_id)
    for line in problems:  # every run shows them: no commit and click order can hide one
        st.error(plain(line))
    st.button(
        "Apply to the running run",
        key="tweak-apply",
        on_click=apply,
        args=(live.run_id,),
        disabled=not changed or bool(problems),
    )
    result = st.session_state.get("tweak-result", {}).get(live.run_id)  # this run's, not another's
    if result and not problems:  # a refused Apply's reason is the field's error line above
        ok, text, pending = result
        if ok and pending and snap.status not in ACTIVE and len(snap.events) <= pending[0]:
            # a stop before the next chunk drops what was queued: say so, not "applied"
            st.warning(
                plain(f"Not applied: the run {snap.status} before its next chunk, so {pending[1]} never took effect.")
            )
        else:
            (st.success if ok else st.error)(plain(text))


def field_errors(run_id: str) -> list[str]:
    """One line per edited field whose value is not allowed, named as its label is (β, ε, α)."""
    errors = []
    for name in sorted(edited(run_id) - {"speed"}):
        try:
            number_fields.number(PARAM_SYMBOLS[name], st.session_state.get(field_key(run_id, name)), RANGES_OF[name])
        except UserError as exc:
            errors.append(str(exc))
    return errors


def apply(run_id: str) -> None:
    """Send the edited fields to the run (it keeps those that differ from its values now)."""
    results = st.session_state.setdefault("tweak-result", {})
    live = state.control(run_id)
    if live is None:
        results[run_id] = (False, "that run is not training in this session any more", None)
        return
    changed = edited(run_id)
    values = {n: st.session_state[field_key(run_id, n)] for n in changed}
    if problems := field_errors(run_id):  # a crafted click on the disabled button
        results[run_id] = (False, problems[0], None)
        return
    if "speed" in values:
        values["speed"] = throttle(values["speed"])
    try:
        sent = live.apply_tweak(values)
    except UserError as exc:  # ConfigError: a value out of its range
        results[run_id] = (False, str(exc), None)
        return
    changed.clear()
    filled(run_id).pop("revision", None)  # fill the fields from the run again
    # with the events already recorded: the panel can tell if the change was dropped by a stop
    results[run_id] = (True, sent.message, (sent.events_before, sent.said) if sent.awaits_chunk else None)
