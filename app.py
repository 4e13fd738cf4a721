"""Train and watch (the home page of `streamlit run app.py`): start runs, stream their curves,
draw what they learned, tweak them while they train, export them.

Layout only: training lives in rlinf.live, figures in rlinf.viz.figures, labels in rlinf.core.labels.
"""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np
import streamlit as st

from rlinf.core.config import ALGOS, RANGES, ConfigError, TrainConfig, parse_betas
from rlinf.core.envs import EDIT_KINDS, CellEdit
from rlinf.core.exact import evaluate, evaluate_capped, solve
from rlinf.core.labels import ALGO_NAMES
from rlinf.core.mdp import EnvError
from rlinf.core.numbers import fmt
from rlinf.core.policy import policy_without_exploration, softmax_policy
from rlinf.core.rollout import ending, play
from rlinf.live import ACTIVE, CapacityError, LiveRun, NotOwnerError, Snapshot
from rlinf.store import library
from rlinf.store.library import CONTINUABLE
from rlinf.store.runstore import StoreError
from rlinf.study.presets import TailStat, preset_tail_stats
from rlinf.viz import figures
from ui import colors, downloads, guard, live_feed, live_figures, menu, server, shared_figures, state, widgets
from ui.keep import keep
from ui.live_feed import labelled
from ui.text import plain

app = st.App(__file__, **server.OPTIONS)
"""The server `streamlit run app.py` starts (Streamlit finds this ASGI app in the file): Streamlit's
own routes, the live feed's (ui.live_feed) and a clean stop (ui.server). Streamlit then runs this
file as the page."""

SPEEDS = (1, 2, 5, 10, 20, 50, 100, 200, 500, "max")
# Episodes per second a run may train at ("max": as fast as the machine goes).
DEFAULT_SPEED = 50
# The study's 1000 episodes in 20 s: slow enough to watch them learn, fast enough not to wait.
FIRST_CHUNK_WAIT_S = 0.6
# After Start, how long the page waits for the runs' first episodes before drawing.
BRISK_S = 5.0
# For this long after a Start the curves refresh twice a second, then once a second.
RUNS_PER_SECOND_OF_REFRESH = 20
MAX_STRETCH = 2.5
# With more than 20 runs training on the server, every viewer's refresh interval stretches in
# proportion, up to 2.5× (2.5 s for the live view): a class of 30 stays live on 2 cores.
STATUS_EVERY_S = 30.0
# The run table's rerun while runs train, besides the one a status change asks for: each
# Streamlit rerun costs the browser 25-60 ms of main thread (docs/load.md), the live lines and
# curves refresh without one (ui.live_feed).
PICTURES_EVERY_S = 15.0
# The grid pictures' refresh while runs train (each says the episode it shows), stretched with load.
PICTURE_LIMIT = 4
# Runs that get grid pictures by default (the user can pick others).
PRESETS = {
    "Fig. 3.4": dict(
        algos=["q", "soft"],
        betas="1",
        claim="The study reports soft Q-learning doing worse than Q-learning at β = 1 on "
        "the deterministic cliff (its Fig. 3.4).",
    ),
    "Fig. 3.5": dict(
        algos=["q", "soft"],
        betas="10",
        claim="The study reports that with rewards ×10 (β = 10) soft Q-learning behaves "
        "much like Q-learning (its Fig. 3.5).",
    ),
}
NUMBER_FIELDS = {  # key: (label, default, range key, step, format)
    "seeds": ("Seeds", 5.0, "seeds", 1.0, "%g"),
    "episodes": ("Episodes", 1000.0, "episodes", 100.0, "%g"),
    "alpha": ("α (step size)", 0.8, "alpha", 0.05, "%g"),
    "gamma": ("γ (discount)", 0.95, "gamma", 0.01, "%g"),
    "eps_start": ("ε start", 0.9, "eps_start", 0.05, "%g"),
    "eps_end": ("ε end", 0.1, "eps_end", 0.05, "%g"),
    "eps_decay": ("ε decay / episode", 0.001, "eps_decay", 0.001, "%g"),
    "max_steps": ("Step cap (0 = env default)", 0.0, "max_steps", 100.0, "%g"),
    "seed": ("First seed", 0.0, "seed", 1.0, "%g"),
}
# Number fields of the form: no widget bounds and no integer widgets (either would silently
# replace what the user typed); configs_for and TrainConfig.validate check every value and the
# page says what is allowed.


# ----------------------------------------------------------------------------------- new runs
def number(where, key: str):
    label, default, range_key, step, fmt = NUMBER_FIELDS[key]
    allowed = RANGES[range_key] + (f"; {RANGES['seed_episodes']}" if key in ("seeds", "episodes") else "")
    return where.number_input(label, step=step, format=fmt, key=keep(key, default), help=f"Allowed: {allowed}")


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
        throttle = None if speed == "max" else float(speed)
        if b[0].button("Start", type="primary", key="start", icon=":material/play_arrow:"):
            start(lambda: configs_for(algos, betas, form_base(env, as_printed)), throttle)
        for col, (name, preset) in zip(b[1:3], PRESETS.items()):
            if col.button(
                f"Run {name} (β = {preset['betas']})",
                key=f"preset-{name}",
                help=f"{' and '.join(ALGO_NAMES[a] for a in preset['algos'])} with the study's "
                "settings, on CliffWalking-v1, with the seeds and speed above",
            ):
                base = dict(env="CliffWalking-v1", seeds=st.session_state["seeds"], as_printed=as_printed)
                start(lambda p=preset, b=base: configs_for(p["algos"], p["betas"], b), throttle, preset=name)
        st.caption(
            f"Speed {speed} episodes/s: move the slider to the left to follow single episodes, "
            "to 'max' to train at full speed; a running run's speed changes under 'Tweak'."
        )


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


def configs_for(algos: list[str], betas: str, base: dict) -> list[TrainConfig]:
    """One config per hard algorithm and one per β for soft Q; ConfigError on bad input."""
    if not algos:
        raise ConfigError("pick at least one algorithm")
    beta_values = parse_betas(betas) if "soft" in algos else (1.0,)
    for name in ("seeds", "episodes", "max_steps", "seed"):
        value = base.get(name)
        if value is None:
            continue
        if not np.isfinite(value) or value != int(value):
            raise ConfigError(f"{name.replace('_', ' ')} must be a whole number in {RANGES[name]}, got {value:g}")
        base[name] = int(value)
    return [
        TrainConfig(algo=algo, beta=beta, **base).validate()
        for algo in algos
        for beta in (beta_values if algo == "soft" else (1.0,))
    ]


def start(make_configs: Callable[[], list[TrainConfig]], throttle: float | None, preset: str | None = None) -> None:
    """Start the runs ``make_configs`` describes; any bad input becomes one st.error line."""
    try:
        configs = make_configs()
        free = state.free_slots()
        if len(configs) > free:
            raise CapacityError(
                f"{len(configs)} runs asked for but this session may start only {free} now "
                f"(this server trains at most {state.manager().max_active} at once; {state.next_free()}): "
                "stop a run or start fewer"
            )
        started = [state.start(config, throttle=throttle).run_id for config in configs]
    except (ConfigError, EnvError, CapacityError, StoreError, ValueError) as exc:
        st.session_state["error"] = str(exc)
        return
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


def refresh_every(active: bool, base: float = 1.0) -> float | None:
    """A polling interval of this page: none when nothing trains, and longer when the server
    trains many runs for many viewers (slower, never silent). Never brisk: a fragment keeps the
    interval of the full run that drew it, and the seconds after a Start are soon over."""
    return interval(active, state.manager(), base=base)


def interval(active: bool, mgr, started_at: float | None = None, base: float = 1.0) -> float | None:
    """The live feed's interval (asked at each of its answers, outside any script run): none when
    nothing trains, brisk in the seconds after a Start at ``started_at``, and longer when the
    server trains many runs for many viewers (slower, never silent)."""
    if not active:
        return None
    busy = len(mgr.active())
    brisk = started_at is not None and time.monotonic() - started_at < BRISK_S
    if busy <= RUNS_PER_SECOND_OF_REFRESH and brisk:
        return base / 2  # brisk only while the server is not busy
    return base * min(MAX_STRETCH, max(1.0, busy / RUNS_PER_SECOND_OF_REFRESH))


# ----------------------------------------------------------------------------------- run table
def my_runs() -> list[LiveRun]:
    mgr = state.manager()
    return [r for r in (mgr.get(i) for i in state.session_run_ids()) if r is not None]


def run_table(lives: list[LiveRun], snaps: list[Snapshot], names: dict[str, str]) -> None:
    """One line per run: what it is, its status and its buttons (icons). How far it is and how
    fast it goes are the live view's run lines (ui.live_feed), refreshed without a rerun."""
    for live, snap in zip(lives, snaps):
        c = st.columns([4.4, 1.6, 1.8], vertical_alignment="center")
        c[0].text(f"{names[snap.run_id]} · {snap.config.env} · {snap.config.seeds} seeds\n{snap.run_id}")
        c[1].text("stopping" if snap.stopping else snap.status)
        mine = state.controls(live.run_id)
        read_only = "" if mine else " (read-only here: another session started this run)"
        with c[2].container(horizontal=True, gap="small"):
            if snap.status == "paused":
                st.button(
                    ":material/play_arrow:",
                    key=f"resume-{live.run_id}",
                    on_click=act,
                    args=(live.run_id, "resume"),
                    help="Resume" + read_only,
                    disabled=not mine or snap.stopping,
                )
            else:
                st.button(
                    ":material/pause:",
                    key=f"pause-{live.run_id}",
                    on_click=act,
                    args=(live.run_id, "pause"),
                    help="Pause" + read_only,
                    disabled=not mine or snap.status != "running" or snap.stopping,
                )
            st.button(
                ":material/stop:",
                key=f"stop-{live.run_id}",
                on_click=act,
                args=(live.run_id, "stop"),
                help="Stop" + read_only,
                disabled=not mine or snap.status not in ACTIVE or snap.stopping,
            )
            st.button(
                ":material/delete:",
                key=f"remove-{live.run_id}",
                on_click=remove,
                args=([live.run_id],),
                help="Remove from this page" + (" and stop it (it stays in the Run library)" if mine else ""),
            )
        if snap.error:
            st.error(plain(f"{names[snap.run_id]} failed: {snap.error}"))
        if snap.warning:
            st.warning(plain(f"{names[snap.run_id]}: {snap.warning}"))


def act(run_id: str, action: str) -> None:
    """Pause, resume or stop a run this session controls (a read-only run ignores the click)."""
    live = state.control(run_id)
    if live is not None:
        getattr(live, action)()


def remove(run_ids: list[str]) -> None:
    for run_id in run_ids:
        state.remove(run_id)


def not_live(live_ids: set[str]) -> int:
    """Runs in this page's URL that no longer train here (e.g. the server restarted): say what
    became of them and offer Continue right here. Returns how many were shown."""
    store, shown = state.store(), 0
    for run_id in [i for i in state.session_run_ids() if i not in live_ids]:
        try:
            record = store.get_run(run_id)
        except (AttributeError, KeyError, StoreError):  # no store, or not in it
            continue
        shown += 1
        c = st.columns([5.4, 2.2, 1.4, 0.4], vertical_alignment="center")
        label = library.current_row(store, record)["label"] or run_id  # with its tweaks, as the library names it
        c[0].text(f"{label} · {record.env} · {run_id}")
        c[1].caption(f"{record.status} at episode {record.episodes_done} (not training on this server)")
        if record.status in CONTINUABLE:  # error too: from its last saved chunk
            c[2].button(
                "Continue",
                key=f"continue-{run_id}",
                on_click=continue_run,
                args=(run_id,),
                icon=":material/play_arrow:",
                help="From its last saved chunk, at the speed set in New runs above (a run's speed is not stored)",
            )
        else:
            c[2].page_link("pages/library.py", label="Run library", icon=":material/folder_open:")
        c[3].button(
            ":material/delete:",
            key=f"remove-{run_id}",
            on_click=remove,
            args=([run_id],),
            help="Remove from this page (it stays in the Run library)",
        )
    return shown


def continue_run(run_id: str) -> None:
    speed = st.session_state.get("speed", DEFAULT_SPEED)
    try:
        state.continue_run(run_id, throttle=None if speed == "max" else float(speed))
    except (CapacityError, StoreError, ValueError, NotOwnerError) as exc:
        st.session_state["error"] = str(exc)


def remove_all() -> None:
    """Every run this page lists, live or stored (not_live's rows), off the page at once."""
    if listed := state.session_run_ids():
        st.columns([5, 1])[1].button(
            "Remove all",
            key="remove-all",
            on_click=remove,
            args=(listed,),
            icon=":material/delete_sweep:",
            help="Remove every run from this page (and stop the ones it started); they stay in the Run library",
        )


# ----------------------------------------------------------------------------------- live view
def curve_options() -> figures.CurveOptions:
    """How curves are smoothed, summarised, scaled and zoomed (kept across pages)."""
    opts = widgets.curve_options("train")
    c1, c2 = st.columns(2)
    y_scale = c1.segmented_control(
        "Return axis",
        figures.Y_SCALES,
        key=keep("train-yscale", "auto"),
        help="auto: symlog when one run's returns reach 30× another's, "
        "so a wandering soft agent and Q-learning stay readable",
    )
    recent = c2.number_input(
        "Show the last N episodes (0 = all)", step=100.0, format="%g", key=keep("train-recent", 0.0)
    )
    if recent != int(recent) or recent < 0:
        st.error(f"the number of recent episodes must be a whole number >= 0, got {recent:g}; showing all")
        recent = 0
    return figures.CurveOptions(**{**opts.__dict__, "y_scale": y_scale or "auto", "recent": int(recent) or None})


def live_panel(lives: list[LiveRun], snaps: list[Snapshot], palette: dict[str, str]) -> None:
    """The run lines and the curves, drawn now and then kept live by the frame itself: it asks the
    live feed for them at the interval the feed names, and asks for a rerun of this fragment
    when a run's status changes (the run table's buttons follow the status)."""
    opts = st.session_state.get("curve-opts", figures.CurveOptions())
    mgr, started_at = state.manager(), st.session_state.get("started_at")
    ids = [r.run_id for r in lives]
    feed = live_feed.Feed(ids, mgr, palette, opts, lambda active: interval(active, mgr, started_at))
    token = st.session_state.setdefault("feed-token", live_feed.new_token())
    live_feed.publish(token, feed)
    now = live_feed.view(snaps, feed)
    lines = {"url": live_feed.PATH, "token": token, "every": now["every"], "runs": now["runs"]}
    live_figures.show(now["figures"], key="curves", feed=lines)
    st.caption("Dotted lines mark where a run's β, ε or α changed or its world was edited (hover for what).")


def live_view() -> None:
    """Everything the run table shows; rerun on a status change and on a slow timer (the run
    lines and curves refresh on their own, ui.live_feed)."""
    lives = my_runs()
    snaps = [r.snapshot() for r in lives]
    if [r.run_id for r in lives] != st.session_state.get("page-runs") or (
        not st.session_state.get("polling") and any(s.status in ACTIVE for s in snaps)
    ):  # a run removed, continued or started here: the pictures, tweaks and export follow it
        st.rerun(scope="app")
    earlier = not_live({r.run_id for r in lives})
    if not snaps:
        live_feed.withdraw(st.session_state.get("feed-token", ""))  # the token serves nothing now
        if not earlier:
            st.info("No runs yet: choose what to train above and press Start, or run one of the study's figures.")
        return
    names, palette = labelled(snaps), colors.run_colors([s.run_id for s in snaps])
    with guard.section("The run table"):
        run_table(lives, snaps, names)
    with guard.section("The curves"):
        live_panel(lives, snaps, palette)
    with guard.section("The study's caption"):
        preset_captions(snaps, names)
    if st.session_state.get("polling") and not any(s.status in ACTIVE for s in snaps):
        st.session_state["polling"] = False
        st.rerun(scope="app")  # stop polling: the next full run builds the fragment without a timer


def preset_captions(snaps: list[Snapshot], names: dict[str, str]) -> None:
    """What the study reports beside what *its* runs measured (last 100 episodes, over seeds)."""
    of = st.session_state.get("preset_runs", {})
    for name, preset in PRESETS.items():
        mine = [s for s in snaps if of.get(s.run_id) == name and s.history.n > 0]
        if not mine:
            continue
        parts = []
        for s in mine:
            n = s.history.n
            tail = s.history.returns[:, max(0, n - 100) : n].mean(axis=1)
            if n < 100:
                so_far = f" (only the {n} episodes so far of {s.config.episodes})"
            else:  # the caption refreshes with the run table, not each second: say when it measured
                so_far = f" (episodes {n - 99}–{n})" if s.status in ACTIVE else ""
            parts.append(f"{plain(names[s.run_id])}: {tail.mean():.1f} ± {tail.std(ddof=0):.1f}{so_far}")
        still = " (still training)" if any(s.status in ACTIVE for s in mine) else ""
        st.caption(
            f"{name}: {preset['claim']} Its runs here measured{still}, as mean return of the last 100 "
            f"episodes (mean ± std over seeds): " + "; ".join(parts) + "."
        )
        if st.button(f"Measure {name} in both modes (30 seeds, about 20 s)", key=f"both-{name}"):
            st.session_state.setdefault("both-modes", {})[name] = both_modes(name)
        if stats := st.session_state.get("both-modes", {}).get(name):
            st.caption(
                f"{name} over seeds 0–29, mean ± std over seeds of the last-100 mean return, textbook-"
                "corrected (random tie-breaking, V(goal) = 0, 10,000-step cap) and as printed (the "
                "appendix code: first-index argmax, no terminal masking, no cap): "
                + "; ".join(
                    f"{t.label}: {t.mean:.1f} ± {t.std:.1f}" + (f" ({t.capped} episodes capped)" if t.capped else "")
                    for t in stats
                )
                + "."
            )


@st.cache_data(max_entries=len(PRESETS), show_spinner="Training 30 seeds of each agent in both modes…")
def both_modes(name: str) -> list[TailStat]:
    """The preset in both modes over 30 seeds: the same for every session, computed once."""
    return preset_tail_stats(name, seeds=30)


# ----------------------------------------------------------------------------------- pictures
PICTURES = {"v": "V(s) and π(a|s) arrows", "q": "Q(s, a) triangles", "visits": "state visits"}
TABLE_PICTURES = {"v": "Q(s, a) table (states × actions)", "visits": "state visits"}
# Worlds without a grid (Taxi) get a states × actions table instead of grid pictures.
MIXED_PICTURES = {"v": "V(s) and π(a|s) arrows (a Q(s, a) table for a world without a grid)", "visits": "state visits"}


def picture_options(snaps: list[Snapshot], names: dict[str, str]) -> dict:
    """Which runs get pictures and how they are drawn; drawn outside the polling fragment."""
    ids = [s.run_id for s in snaps]
    chosen = widgets.pick_runs(st, "Pictures of", ids, names, "pic-runs", limit=PICTURE_LIMIT)
    if len(ids) > len(chosen):
        st.caption(f"Pictures of {len(chosen)} of {len(ids)} runs: add others in 'Pictures of'.")
    grids = {s.mdp.grid is not None for s in snaps if s.run_id in chosen}
    kinds = PICTURES if grids == {True} else TABLE_PICTURES if grids == {False} else MIXED_PICTURES
    c = st.columns(4)
    kind = c[0].radio("Picture", tuple(kinds), format_func=kinds.get, key=keep("pic-kind", "v"))
    kind = kind if kind in kinds else "v"
    seed = c[1].selectbox("Q-table of", ("mean over seeds", "first seed"), key=keep("pic-seed", "mean over seeds"))
    scale = c[2].radio(
        "Colour scale",
        ("shared", "one per picture"),
        key=keep("pic-scale", "shared"),
        help="Shared: compare runs on one scale. One per picture: a run with a "
        "very different range does not wash the others out.",
    )
    numbers = c[3].toggle("Numbers in cells", key=keep("pic-numbers", True))
    path = c[3].toggle("Greedy path", key=keep("pic-path", False))
    return dict(ids=chosen, kind=kind, seed=seed, scale=scale, numbers=numbers, path=path)


def pictures() -> None:
    """The chosen runs' grid pictures, refreshed less often than the curves."""
    opts = st.session_state.get("pic-opts")
    if not opts or not opts["ids"]:
        return
    mgr = state.manager()
    snaps = [r.snapshot() for r in (mgr.get(i) for i in opts["ids"]) if r is not None]
    if not snaps:
        return
    everyone = [r.snapshot() for r in my_runs()]
    names, palette = labelled(everyone), colors.run_colors([s.run_id for s in everyone])
    pics = [agent_picture(s, opts["seed"]) for s in snaps]
    field = "q" if opts["kind"] == "q" else "v"
    shared = figures.shared_range(pics, field) if opts["scale"] == "shared" else None
    if any(s.config.uses_beta for s in snaps):
        st.caption(
            "Soft agents are drawn in reward units (Q/β, V = log Σ exp Q / β), so hard and soft "
            "agents share one colour scale; arrows are π(a|s) (greedy with ties split — to the first "
            "action for runs as printed, as the study's code breaks them — or softmax)."
        )
    charts = []
    for s, pic in zip(snaps, pics):
        zr = shared or figures.shared_range([pic], field)
        name, color = names.get(s.run_id, s.label), palette.get(s.run_id)
        name = f"{name} · episode {s.episodes_done}"  # pictures refresh every few seconds: say when
        key = (
            s.run_id,
            s.episodes_done,
            s.world_rev,
            s.hyper.beta,
            opts["kind"],
            opts["seed"],
            opts["numbers"],
            opts["path"],
            tuple(zr),
            name,
            color,
        )
        charts.append(
            shared_figures.figure(key, lambda s=s, p=pic, z=zr, n=name, c=color: picture_json(opts, s, p, z, n, c))
        )
    live_figures.show(charts, key=f"pictures-{opts['kind']}")


def agent_picture(s: Snapshot, seed: str) -> figures.AgentPicture:
    q = s.q.mean(axis=0) if seed == "mean over seeds" else s.q[0]
    return figures.agent_picture(
        s.mdp, q, s.visits.sum(axis=0), soft=s.config.uses_beta, beta=s.hyper.beta, ties=s.config.ties
    )


def picture_json(opts: dict, s: Snapshot, pic: figures.AgentPicture, zrange, name: str, color: str | None) -> str:
    if opts["kind"] == "v":
        fig = figures.value_figure(
            s.mdp, pic, title=name, zrange=zrange, numbers=opts["numbers"], path=opts["path"], title_color=color
        )
    elif opts["kind"] == "q":
        fig = figures.q_figure(s.mdp, pic, title=name, zrange=zrange, title_color=color)
    else:
        fig = figures.visits_figure(s.mdp, pic, title=name)
    return live_figures.figure_json(fig)


# ----------------------------------------------------------------------------------- tweaks
TWEAK_FIELDS = ("beta", "epsilon", "alpha", "speed")


def tweak_key(run_id: str, name: str) -> str:
    return f"tweak-{name}-{run_id}"


def current_values(live: LiveRun) -> dict:
    snap = live.snapshot()
    return {
        "beta": snap.hyper.beta,
        "epsilon": round(snap.hyper.epsilon(snap.episodes_done), 6),
        "alpha": snap.hyper.alpha,
        "speed": speed_value(live.throttle),
    }


def speed_value(throttle: float | None) -> int | float | str:
    """A run's throttle as the speed pickers spell it (50.0 is 50: pickers match by text)."""
    if throttle is None:
        return "max"
    return int(throttle) if float(throttle).is_integer() else throttle


def touched(run_id: str) -> set[str]:
    return st.session_state.setdefault("tweak-touched", {}).setdefault(run_id, set())


def shown(run_id: str) -> dict:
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
    now, edited, filled = current_values(live), touched(live.run_id), shown(live.run_id)
    revision = (len(snap.events), live.throttle)
    if filled.get("revision") != revision:
        for name in TWEAK_FIELDS:
            if name not in edited:
                st.session_state[tweak_key(live.run_id, name)] = filled[name] = now[name]
        filled["revision"] = revision
    beta_now = f"β {now['beta']:g} · " if snap.config.uses_beta else ""
    st.caption(  # drawn by this page run, not refreshed each second (the run's live line is): say when
        f"At episode {snap.episodes_done} (when this panel was drawn): {beta_now}ε {now['epsilon']:g} · "
        f"α {now['alpha']:g} · speed {now['speed']} episodes/s"
    )
    speeds = SPEEDS if now["speed"] in SPEEDS else tuple(sorted({*SPEEDS[:-1], now["speed"]})) + ("max",)

    def mark(name: str):
        def touch() -> None:
            edited.add(name)
            st.session_state.get("tweak-result", {}).pop(live.run_id, None)  # it no longer describes the form

        return touch

    c1, c2, c3, c4 = st.columns(4)
    c1.number_input(
        "β",
        key=tweak_key(live.run_id, "beta"),
        format="%g",
        step=1.0,
        on_change=mark("beta"),
        disabled=not snap.config.uses_beta,
        help=f"Allowed: {RANGES['beta']}",
    )
    c2.number_input(
        "ε (constant from now)",
        key=tweak_key(live.run_id, "epsilon"),
        format="%g",
        step=0.01,
        on_change=mark("epsilon"),
        help=f"Allowed: {RANGES['epsilon']}; ends the schedule",
    )
    c3.number_input(
        "α",
        key=tweak_key(live.run_id, "alpha"),
        format="%g",
        step=0.05,
        on_change=mark("alpha"),
        help=f"Allowed: {RANGES['alpha']}",
    )
    c4.select_slider("Speed (episodes/s)", speeds, key=tweak_key(live.run_id, "speed"), on_change=mark("speed"))
    st.button(
        "Apply to the running run", key="tweak-apply", on_click=apply_tweak, args=(live.run_id,), disabled=not edited
    )
    if message := st.session_state.get("tweak-result", {}).get(live.run_id):  # this run's, not another's
        kind, text, *pending = message
        if kind == "ok" and pending and snap.status not in ACTIVE and len(snap.events) <= pending[0]:
            # a stop before the next chunk drops what was queued: say so, not "applied"
            st.warning(
                plain(f"Not applied: the run {snap.status} before its next chunk, so {pending[1]} never took effect.")
            )
        else:
            (st.success if kind == "ok" else st.error)(plain(text))


def apply_tweak(run_id: str) -> None:
    """Send the edited fields that differ from the run's values now; nothing else."""
    results = st.session_state.setdefault("tweak-result", {})
    live = state.control(run_id)
    if live is None:
        results[run_id] = ("error", "that run is not training in this session any more")
        return
    before = live.snapshot()
    if (status := before.status) not in ACTIVE:
        results[run_id] = ("error", f"that run is {status}: there is no next chunk to apply a change to")
        return
    edited, filled, now = touched(run_id), shown(run_id), current_values(live)
    values = {n: st.session_state[tweak_key(run_id, n)] for n in edited}
    # What differs from the run as it is now (not from what the fields were filled with, which a
    # decaying ε has left behind); a touched ε is always sent: it also ends the schedule.
    values = {n: v for n, v in values.items() if n == "epsilon" or v != now[n]}
    changes = {n: float(v) for n, v in values.items() if n != "speed"}
    try:
        if changes:
            live.set_params(**changes)
        if "speed" in values:
            live.set_throttle(None if values["speed"] == "max" else float(values["speed"]))
    except (ConfigError, ValueError) as exc:
        results[run_id] = ("error", str(exc))
        return
    edited.clear()
    filled.pop("revision", None)  # fill the fields from the run again
    said = ", ".join(f"{n} → {v:g}" if isinstance(v, float) else f"{n} → {v}" for n, v in values.items())
    recorded = " the CSV records each β, ε or α change in its episode's row." if changes else ""
    if "beta" in changes and before.config.uses_beta and now["beta"] != changes["beta"]:
        factor = changes["beta"] / now["beta"]
        recorded += f" The soft Q-table is rescaled by {factor:g}: its values in reward units (Q/β) stay."
    when = "when the run resumes" if status == "paused" else "from the next chunk"
    verb = "Queued" if status == "paused" else "Applied"
    text = f"{verb} {said or 'nothing (no value differs from the run now)'} {when};{recorded}"
    # with the events already recorded: the panel can tell if the change was dropped by a stop
    results[run_id] = ("ok", text, len(before.events), said) if changes else ("ok", text)


def pick(items: list, key: str, names: dict[str, str], where=st):
    """A run (or snapshot) chosen by id and shown by its current label."""
    by_id = {item.run_id: item for item in items}
    return by_id[widgets.pick_run(where, "Run", list(by_id), names, key)]


# ----------------------------------------------------------------------------------- world, watch, exact
def edit_world(lives: list[LiveRun], names: dict[str, str]) -> None:
    """Change a cell of a running run's world: the agent re-routes, the exact solvers see it too."""
    if not lives:
        st.info("Only runs this session started can be edited; the others here are read-only.")
        return
    live = pick(lives, "edit-run", names)
    snap = live.snapshot()
    if snap.mdp.grid is None:
        st.info("This env is not a grid world.")
        return
    rows, cols = snap.mdp.grid.shape
    c1, c2, c3, c4 = st.columns(4)
    row = c1.number_input("Row", step=1.0, format="%g", key=keep("edit-row", 2.0), help=f"0..{rows - 1}")
    col = c2.number_input("Column", step=1.0, format="%g", key=keep("edit-col", 6.0), help=f"0..{cols - 1}")
    kind = c3.selectbox("Make it", EDIT_KINDS, key=keep("edit-kind", "cliff"))
    reward = c4.number_input("Reward (kind = reward)", step=1.0, key=keep("edit-reward", -10.0))
    if st.button("Apply edit", key="edit-apply"):
        if not (0 <= row < rows and 0 <= col < cols and row == int(row) and col == int(col)):
            st.error(f"row must be a whole number in 0..{rows - 1} and column in 0..{cols - 1}, got ({row:g}, {col:g})")
            return
        try:
            revision = live.edit_cell(
                CellEdit(int(row * cols + col), kind, float(reward) if kind == "reward" else None)
            )
            when = "when the run resumes" if live.snapshot().status == "paused" else "from the next chunk"
            st.success(f"Cell ({row:g}, {col:g}) becomes {kind} {when} (world revision {revision}).")
        except (ValueError, EnvError) as exc:
            st.error(plain(exc))


def watch(snaps: list[Snapshot], names: dict[str, str]) -> None:
    """Play one episode of a learned policy over its V heatmap, step by step, in the browser."""
    c1, c2, c3, c4 = st.columns(4)
    snap = pick(snaps, "watch-run", names, c1)
    if snap.mdp.grid is None:
        st.info("Watching needs a grid world.")
        return
    seeds = snap.config.seed_list
    train_seed = c2.selectbox("Q-table of training seed", seeds, key="watch-train-seed")
    kind = c3.radio("Policy", ("greedy", "softmax"), horizontal=True, key=keep("watch-kind", "greedy"))
    episode_seed = c4.number_input("Episode seed", step=1.0, format="%g", key=keep("watch-seed", 0.0), help="0..10,000")
    if not (0 <= episode_seed <= 10_000 and episode_seed == int(episode_seed)):
        st.error(f"the episode seed must be a whole number in 0..10,000, got {episode_seed:g}")
        return
    q = snap.q[seeds.index(train_seed)]
    pic = figures.agent_picture(snap.mdp, q, snap.visits.sum(axis=0), soft=snap.config.uses_beta, beta=snap.hyper.beta)
    # greedy as the run itself breaks ties
    pi = softmax_policy(q) if kind == "softmax" else policy_without_exploration(q, soft=False, ties=snap.config.ties)
    episode = play(snap.mdp, pi, seed=int(episode_seed), max_steps=300)
    base = figures.value_figure(snap.mdp, pic, title="", numbers=False)
    end = ending(snap.mdp, episode, cap=300)
    title = (
        f"{names[snap.run_id]}, Q of training seed {train_seed}, {kind} policy, episode seed "
        f"{episode_seed:g}: return {episode.total_return:g} in {len(episode.actions)} steps, {end}"
    )
    st.plotly_chart(
        figures.episode_animation(snap.mdp, base, episode.states, title=title), key="watch-fig", width="content"
    )


def exact_check(snaps: list[Snapshot], names: dict[str, str]) -> None:
    """The learner beside the exact solution of its (possibly edited) world, solved with the
    run's own conventions (as printed or corrected); the other convention's gap is said too."""
    snap = pick(snaps, "exact-run", names)
    method, printed = ("soft" if snap.config.uses_beta else "hard"), snap.config.as_printed
    beta, gamma = snap.hyper.beta, snap.hyper.gamma
    try:
        sol, other = (solve(snap.mdp, method, beta=beta, gamma=gamma, as_printed=p) for p in (printed, not printed))
    except ValueError as exc:
        st.error(plain(exc))
        return
    visits, soft = snap.visits.sum(0), snap.config.uses_beta
    ties = snap.config.ties  # the run's own reading of its Q-table (the Q CSV's pi)
    learned = figures.agent_picture(snap.mdp, snap.q.mean(axis=0), visits, soft=soft, beta=beta, ties=ties)
    exact = figures.agent_picture(snap.mdp, sol.q, visits, soft=method == "soft", beta=beta)
    away = figures.agent_picture(snap.mdp, other.q, visits, soft=method == "soft", beta=beta)
    gap, other_gap = np.nanmax(np.abs(learned.v - exact.v)), np.nanmax(np.abs(learned.v - away.v))
    cap = snap.hyper.max_steps
    setting = f"β = {beta:g}, γ = {gamma:g}" if method == "soft" else f"γ = {gamma:g}"
    mode = (
        "as printed (the appendix code: V(goal) = log|A| in the soft backup, first-index argmax)"
        if printed
        else "corrected (V(goal) = 0, greedy ties split evenly)"
    )
    st.caption(
        f"Exact {method} solution ({setting}), {mode}, like this run; {outcomes(snap.mdp, sol.pi, cap)}. "
        f"The learned policy (mean Q over seeds, {'softmax' if soft else 'greedy, ties ' + ties}): "
        f"{outcomes(snap.mdp, learned.pi, cap)}. Largest |V_learned − V_exact| = {gap:.2f} (reward units); "
        f"against the solution {'corrected' if printed else 'as printed'} instead: {other_gap:.2f}."
    )
    zr = figures.shared_range([learned, exact], "v")
    for pic, title, key in (
        (learned, "learned (mean Q over seeds)", "exact-learned"),
        (exact, f"exact ({method}{', as printed' if printed else ''})", "exact-exact"),
    ):
        st.plotly_chart(figures.value_figure(snap.mdp, pic, title=title, zrange=zr), key=key, width="content")


CAP_EVALUATED = 20_000
"""Steps the exact check pushes the episode distribution through (about 0.1-0.2 s): a run's cap
beyond it is judged by the probability of lasting that long."""


def outcomes(mdp, pi: np.ndarray, cap: int) -> str:
    """Expected return and length of ``pi`` with no step cap and within the run's cap (which
    training applies): a policy that wanders is judged on both sides of that convention."""
    free = evaluate(mdp, pi)
    if free.expected_return is None:
        text = "with no step cap it may never end"
    else:
        text = f"expected return {fmt(free.expected_return)} in {fmt(free.expected_length)} steps with no step cap"
    c = evaluate_capped(mdp, pi, min(cap, CAP_EVALUATED))
    if c.p_cut < 1e-12:
        return text + f"; the run's {cap:,}-step cap cuts no episode"
    if cap > CAP_EVALUATED:
        return text + f"; P(an episode outlasts {CAP_EVALUATED:,} steps) = {c.p_cut:.2g}, the run's cap is {cap:,}"
    return text + (
        f"; within the run's {cap:,}-step cap, {fmt(c.expected_return)} in {fmt(c.expected_length)} steps"
        f" ({c.p_cut:.1%} of episodes cut)"
    )


# ----------------------------------------------------------------------------------- export
def export(lives: list[LiveRun], names: dict[str, str]) -> None:
    """Episodes and Q-table CSVs of the chosen runs (all on screen by default, new ones join)."""
    by_id = {r.run_id: r for r in lives}
    ids = widgets.pick_runs(st, "Runs", list(by_id), names, "export-runs")
    downloads.live_exports(st, [by_id[i] for i in ids])


# ----------------------------------------------------------------------------------- the page
def main() -> None:
    """The page, run by Streamlit as the script ``__main__`` (importing this file defines ``app`` only)."""
    menu.page("app.py")
    st.title("Standard vs soft Q-learning, trained live")
    st.caption(
        "Soft (maximum-entropy) Q-learning is inference in a graphical model where "
        "p(optimal | s, a) ∝ exp(β·r): β, the reward scale, is an inverse temperature."
    )
    with guard.section("The form"):
        new_runs_form()
    if "error" in st.session_state:
        st.error(plain(st.session_state.pop("error")))
    if problem := state.store_problem():
        st.warning(plain(f"Runs are not being saved: {problem}"))
    lives = my_runs()
    active = any(r.status in ACTIVE for r in lives)
    st.session_state["polling"] = active
    st.session_state["page-runs"] = [r.run_id for r in lives]  # what this full run drew
    with st.expander("Curve options", expanded=False), guard.section("Curve options"):
        st.session_state["curve-opts"] = curve_options()
    st.fragment(run_every=STATUS_EVERY_S if active else None)(live_view)()
    if lives:
        snaps = [r.snapshot() for r in lives]
        names = labelled(snaps)
        with st.container(border=True, key="pictures"), guard.section("The pictures"):
            st.session_state["pic-opts"] = picture_options(snaps, names)
            st.fragment(run_every=refresh_every(active, base=PICTURES_EVERY_S))(pictures)()
        remove_all()
        mine = [r for r in lives if state.controls(r.run_id)]
        sections = [
            ("tweak", "Tweak a running run (β, ε, α, speed)", lambda: tweak(mine, names)),
            ("edit", "Edit the world while it learns", lambda: edit_world(mine, names)),
            ("watch", "Watch the agent", lambda: watch(snaps, names)),
            ("exact", "Check against the exact solution", lambda: exact_check(snaps, names)),
        ]
        for key, title, draw in sections:  # lazy: a closed section costs the page nothing
            section = st.expander(title, key=f"open-{key}", on_change="rerun")
            with section, guard.section(title):
                if section.open:
                    draw()
        with st.expander("Export CSV", expanded=True), guard.section("Export"):
            export(lives, names)
    else:
        remove_all()  # only stored rows (e.g. after a restart): they can be cleared too


if __name__ == "__main__":
    main()
