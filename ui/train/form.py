"""New runs: the form at the top of the Train page, Start, and the study's presets."""

from __future__ import annotations

import time
from collections.abc import Callable

import streamlit as st

from rlinf.core.config import ALGOS, PARAMS, RANGES, TrainConfig, configs_for, parse_betas, whole
from rlinf.core.errors import UserError
from rlinf.core.fields import ALLOWED, check_field
from rlinf.core.labels import ALGO_NAMES
from rlinf.live import ACTIVE, CapacityError
from rlinf.study import presets
from ui import state, widgets
from ui.keep import keep
from ui.text import plain

SPEEDS = (1, 2, 5, 10, 20, 50, 100, 200, 500, "max")
# Episodes per second a run may train at ("max": as fast as the machine goes).
DEFAULT_SPEED = 50
# The study's 1000 episodes in 20 s: slow enough to watch them learn, fast enough not to wait.
FIRST_CHUNK_WAIT_S = 0.6
# After Start, how long the page waits for the runs' first episodes before drawing.
FORM_DEFAULTS = {"seeds": 5}
"""Where the form starts other than TrainConfig's defaults: five seeds, so the curves have a band."""
TEXT_FIELDS = ("seeds", "episodes")
"""Counts typed as text: a letter typed there is quoted in the error as typed (a number field
would have turned it into 0 and said "got 0")."""
NUMBER_FIELDS = ("alpha", "gamma", "eps_start", "eps_end", "eps_decay", "max_steps", "seed")
"""Number fields of the form, each drawn from its spec (rlinf.core.config.PARAMS): no widget
bounds and no integer widgets (either would silently replace what the user typed), and no
default value in the widget (cleared, a field is empty, not silently 0). Every page run checks
every field (field_errors) and shows one line per bad one under the form, so an error never
depends on whether Start's click or the field's commit reached the server first; configs_for
and TrainConfig.validate check the whole config at Start."""


def form_default(key: str) -> float | int:
    """The value a field starts at: TrainConfig's default unless FORM_DEFAULTS says otherwise
    (no step cap is 0 in the form)."""
    value = FORM_DEFAULTS.get(key, getattr(TrainConfig(), key))
    return 0 if value is None else value


LONG_S = 600.0
"""A start expected to take longer than this says how long, before it trains."""


def expected_duration(speed: int | str) -> str:
    """' A start of 1,000,000 episodes takes ≈ 5 h 33 min at 50 episodes/s.' when it takes long
    (runs train side by side, so that is the time of each); '' otherwise or with a bad field."""
    try:
        episodes = int(check_field("episodes", st.session_state.get("episodes")))
    except UserError:
        return ""
    if speed == "max" or episodes / float(speed) < LONG_S:
        return ""
    minutes = round(episodes / float(speed) / 60)
    hours, minutes = divmod(minutes, 60)
    took = f"{hours} h {minutes} min" if hours else f"{minutes} min"
    return f" A start of {episodes:,} episodes takes ≈ {took} at {speed} episodes/s."


def throttle(speed: int | str) -> float | None:
    """A speed picker's value as a run's throttle (episodes/s; None trains at full speed)."""
    return None if speed == "max" else float(speed)


def number(where, key: str):
    spec = PARAMS[key]
    if key in TEXT_FIELDS:
        allowed = f"a whole number in {RANGES[key]}; {RANGES['seed_episodes']}"
        return where.text_input(spec.label, key=keep(key, str(form_default(key))), help=f"Allowed: {allowed}")
    return where.number_input(
        spec.label,
        value=None,
        step=spec.step,
        format="%g",
        key=keep(key, float(form_default(key))),
        help=f"Allowed: {ALLOWED[key]}",
    )


def field_errors(algos: list[str]) -> list[str]:
    """One line per field of the form whose value is not allowed, naming it as its label does
    (β only when soft Q is picked: it is ignored otherwise)."""
    ss, errors = st.session_state, []
    for key in (*TEXT_FIELDS, *NUMBER_FIELDS):
        try:
            check_field(key, ss.get(key))
        except UserError as exc:
            errors.append(str(exc))
    if "soft" in algos:
        try:
            parse_betas(ss.get("betas") or "", "β")
        except UserError as exc:
            errors.append(str(exc))
    return errors


def new_runs_form() -> None:
    """The form at the top of the page: what to train, Start, and the study's presets."""
    with st.container(border=True, key="new-runs"):
        st.markdown("**New runs**")
        c = st.columns([2, 2.4, 1.2, 0.9, 1.1, 1.6])
        env = c[0].selectbox("Environment", widgets.ENV_CHOICES, key=keep("env", widgets.ENV_CHOICES[0]))
        algos = c[1].multiselect("Algorithms", ALGOS, key=keep("algos", ["q", "soft"]), format_func=ALGO_NAMES.get)
        betas = c[2].text_input(
            "β for soft Q", key=keep("betas", "1"), help=f"Comma-separated, one run each; allowed: {RANGES['beta']}"
        )
        number(c[3], "seeds")
        number(c[4], "episodes")
        speed = c[5].select_slider(
            "Speed (episodes/s)",
            SPEEDS,
            key=keep("speed", DEFAULT_SPEED),
            help="Runs stream at this rate so you can watch them learn; 'max' trains as fast as the machine goes.",
        )
        with st.expander("More settings: α, γ, ε schedule, step cap, first seed"):
            m = st.columns(5)
            for i, key in enumerate(("alpha", "gamma", "eps_start", "eps_end", "eps_decay")):
                number(m[i], key)
            m = st.columns(5)
            number(m[0], "max_steps")
            number(m[1], "seed")
        b = st.columns([1, 1.6, 1.6, 2.4], vertical_alignment="center")
        as_printed = b[3].toggle(
            "As printed (the study's code)",
            key=keep("as_printed", False),
            help="First-index argmax, no terminal masking, no step cap: the "
            "appendix code exactly. Off: the textbook-correct learners.",
        )
        errors = field_errors(algos)
        for line in errors:  # every run shows them: no click and commit order can hide one
            st.error(plain(line))
        if b[0].button("Start", type="primary", key="start", icon=":material/play_arrow:") and not errors:
            start(lambda: configs_for(algos, betas, form_base(env, as_printed)), throttle(speed))
        for col, name in zip(b[1:3], presets.STUDY_PRESETS):
            agents = " and ".join(ALGO_NAMES[algo] for algo, _ in presets.STUDY_PRESETS[name])
            if col.button(
                f"Run {name} (β = {presets.preset_beta(name):g})",
                key=f"preset-{name}",
                help=f"{agents} with the study's settings, on CliffWalking-v1, with the seeds and speed above",
            ):
                start(lambda n=name: preset_configs(n, as_printed), throttle(speed), preset=name)
        st.caption(
            f"Speed {speed} episodes/s: move the slider to the left to follow single episodes, "
            "to 'max' to train at full speed; a running run's speed changes under 'Tweak'." + expected_duration(speed)
        )


ERROR = "form-error"
"""Why the last Start started nothing, with the form's values then: shown on every run until a
value changes or a Start succeeds (never popped by the run that drew it, which a rerun arriving
under load can throw away before the browser sees it)."""
FORM_KEYS = ("env", "algos", "betas", "speed", "as_printed", *TEXT_FIELDS, *NUMBER_FIELDS)


def form_state() -> tuple:
    """The form's values as a Start reads them."""
    return tuple(repr(st.session_state.get(k)) for k in FORM_KEYS)


def start_error() -> str | None:
    """Why the last Start started nothing, while the form still holds the values it refused."""
    kept = st.session_state.get(ERROR)
    if kept is None:
        return None
    if kept[1] != form_state():
        del st.session_state[ERROR]
        return None
    return kept[0]


def preset_configs(name: str, as_printed: bool) -> list[TrainConfig]:
    """A study preset with the form's seed count (ConfigError if it is not one)."""
    seeds = whole("seeds", st.session_state["seeds"])
    return presets.preset_configs(name, as_printed=as_printed, seeds=seeds)


def form_base(env: str, as_printed: bool) -> dict:
    """The form's shared settings as TrainConfig fields (checked by TrainConfig.validate)."""
    ss = st.session_state
    return dict(
        env=env,
        seeds=ss["seeds"],
        episodes=ss["episodes"],
        alpha=ss["alpha"],
        gamma=ss["gamma"],
        eps_start=ss["eps_start"],
        eps_end=ss["eps_end"],
        eps_decay=ss["eps_decay"],
        max_steps=ss["max_steps"] or None,
        seed=ss["seed"],
        as_printed=as_printed,
    )


def start(make_configs: Callable[[], list[TrainConfig]], throttle: float | None, preset: str | None = None) -> None:
    """Start the runs ``make_configs`` describes; any bad input becomes one st.error line."""
    try:
        configs = make_configs()
        free, cap = state.free_and_why()  # which cap binds: the server's, the browser's or the address's
        if len(configs) > free:
            raise CapacityError(
                f"{len(configs)} runs asked for but this session may start only {free} now ({cap}): "
                "stop a run or start fewer"
            )
        started = [state.start(config, throttle=throttle).run_id for config in configs]
    except UserError as exc:
        st.session_state[ERROR] = (str(exc), form_state())
        return
    st.session_state.pop(ERROR, None)
    if preset is not None:
        st.session_state.setdefault("preset_runs", {}).update({run_id: preset for run_id in started})
    st.session_state["started_at"] = time.monotonic()
    first_chunks(started)


def first_chunks(run_ids: list[str], wait_s: float = FIRST_CHUNK_WAIT_S) -> None:
    """Wait a moment for the new runs' first episodes, so this very page run draws a curve."""
    mgr, deadline = state.manager(), time.monotonic() + wait_s
    while time.monotonic() < deadline:
        snaps = [r.snapshot() for r in (mgr.get(i) for i in run_ids) if r is not None]
        if all(s.episodes_done > 0 or s.status not in ACTIVE for s in snaps):
            return
        time.sleep(0.02)
