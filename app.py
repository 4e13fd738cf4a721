"""Train and watch: start runs, stream their curves, draw what they learned, tweak, export."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import streamlit as st

from rlinf import figures
from rlinf.config import ALGOS, ConfigError, TrainConfig
from rlinf.envs import EDIT_KINDS, CellEdit
from rlinf.exact import evaluate, solve
from rlinf.export import EPISODE_COLUMNS, Q_COLUMNS, concat, to_csv_text
from rlinf.mdp import EnvError
from rlinf.policy import greedy_policy, softmax_policy
from rlinf.rollout import play
from rlinf.runs import CapacityError, LiveRun, Snapshot
from ui import menu, state, widgets

PRESETS = {
    "Fig. 3.4": dict(algos=["q", "soft"], betas="1",
                     caption="The study reports soft Q-learning doing worse than Q-learning at β = 1 on "
                             "the deterministic cliff (its Fig. 3.4)."),
    "Fig. 3.5": dict(algos=["q", "soft"], betas="10",
                     caption="The study reports that with rewards ×10 (β = 10) soft Q-learning behaves "
                             "much like Q-learning (its Fig. 3.5)."),
}  # fmt: skip


def new_runs_form() -> None:
    """Sidebar: env, algorithms, hyperparameters, seeds; Start."""
    sb = st.sidebar
    sb.header("New runs")
    env = sb.selectbox("Environment", widgets.ENV_CHOICES, key="env")
    algos = sb.multiselect("Algorithms", ALGOS, default=["q", "soft"], key="algos",
                           format_func=widgets.ALGO_NAMES.get)  # fmt: skip
    betas = sb.text_input("β for soft Q (comma-separated: one run each)", "1", key="betas")
    c1, c2 = sb.columns(2)
    seeds = c1.number_input("Seeds", 1, 100, 5, key="seeds")
    episodes = c2.number_input("Episodes", 1, 100_000, 1000, step=100, key="episodes")
    alpha = c1.number_input("α", 0.0, 1.0, 0.8, 0.05, key="alpha")
    gamma = c2.number_input("γ", 0.0, 1.0, 0.95, 0.01, key="gamma")
    eps_start = c1.number_input("ε start", 0.0, 1.0, 0.9, 0.05, key="eps_start")
    eps_end = c2.number_input("ε end", 0.0, 1.0, 0.1, 0.05, key="eps_end")
    eps_decay = c1.number_input("ε decay / episode", 0.0, 1.0, 0.001, 0.001, format="%.4f", key="eps_decay")
    max_steps = c2.number_input("Step cap (0 = env default)", 0, 1_000_000, 0, key="max_steps")
    speed = sb.radio("Speed", ("as fast as it goes", "throttled"), horizontal=True, key="speed")
    throttle = sb.slider("episodes / s", 1, 200, 20, key="throttle") if speed == "throttled" else None
    if sb.button("Start", type="primary", key="start"):
        base = dict(env=env, seeds=int(seeds), episodes=int(episodes), alpha=alpha, gamma=gamma,
                    eps_start=eps_start, eps_end=eps_end, eps_decay=eps_decay,
                    max_steps=int(max_steps) or None)  # fmt: skip
        start(lambda: configs_for(algos, betas, base), throttle)
    sb.divider()
    sb.subheader("The study in one click")
    for name, preset in PRESETS.items():
        if sb.button(f"Run {name} ({', '.join(widgets.ALGO_NAMES[a] for a in preset['algos'])}, β = {preset['betas']})",
                     key=f"preset-{name}"):  # fmt: skip
            st.session_state["preset"] = name
            start(lambda: configs_for(preset["algos"], preset["betas"], dict(env="CliffWalking-v1", seeds=int(seeds))), None)


def configs_for(algos: list[str], betas: str, base: dict) -> list[TrainConfig]:
    """One config per hard algorithm and one per β for soft Q; ConfigError on bad text."""
    try:
        beta_values = [float(b) for b in betas.replace(";", ",").split(",") if b.strip()]
    except ValueError:
        raise ConfigError(f"β values must be numbers separated by commas, got {betas!r}") from None
    if "soft" in algos and not beta_values:
        raise ConfigError("give at least one β for soft Q-learning")
    configs = []
    for algo in algos:
        for beta in beta_values if algo == "soft" else [1.0]:
            configs.append(TrainConfig(algo=algo, beta=beta, **base).validate())
    if not configs:
        raise ConfigError("pick at least one algorithm")
    return configs


def start(make_configs: Callable[[], list[TrainConfig]], throttle: float | None) -> None:
    """Start the runs ``make_configs`` describes; any bad input becomes one st.error line."""
    mgr = state.manager()
    ids = state.session_run_ids()
    try:
        configs = make_configs()
        free = mgr.free_slots()
        if configs and len(configs) > free:
            raise CapacityError(f"{len(configs)} runs asked for but only {free} of this server's "
                                f"{mgr.max_active} training slots are free: stop a run or start fewer")  # fmt: skip
        for config in configs or []:
            ids.append(mgr.start(config, throttle=throttle).run_id)
    except (ConfigError, EnvError, CapacityError, ValueError) as exc:
        st.session_state["error"] = str(exc)
    state.set_session_run_ids(ids)


def my_runs() -> list[LiveRun]:
    mgr = state.manager()
    return [r for r in (mgr.get(i) for i in state.session_run_ids()) if r is not None]


def run_table(lives: list[LiveRun], snaps: list[Snapshot]) -> None:
    """One line per run: status, progress, speed, and its buttons."""
    for live, snap in zip(lives, snaps):
        c = st.columns([3, 2, 2, 1, 1, 1])
        c[0].markdown(f"**{snap.label}** · {snap.config.env} · {snap.config.seeds} seeds  \n`{snap.run_id}`")
        c[1].progress(snap.episodes_done / snap.config.episodes,
                      text=f"{snap.status} · episode {snap.episodes_done}/{snap.config.episodes}")  # fmt: skip
        c[2].caption(f"{snap.steps_per_s / 1e6:.1f} M steps/s · ε {snap.hyper.epsilon(snap.episodes_done):.3f}"
                     + (f" · β {snap.hyper.beta:g}" if snap.config.uses_beta else ""))  # fmt: skip
        if snap.status == "paused":
            c[3].button("Resume", key=f"resume-{live.run_id}", on_click=live.resume)
        else:
            c[3].button("Pause", key=f"pause-{live.run_id}", on_click=live.pause, disabled=snap.status != "running")
        c[4].button("Stop", key=f"stop-{live.run_id}", on_click=live.stop, disabled=snap.status not in ("running", "paused"))
        c[5].button("Remove", key=f"remove-{live.run_id}", on_click=remove, args=(live.run_id,))
        if snap.error:
            st.error(f"{snap.label} failed: {snap.error}")
        if snap.warning:
            st.warning(f"{snap.label}: {snap.warning}")


def remove(run_id: str) -> None:
    state.manager().remove(run_id)
    state.set_session_run_ids([i for i in state.session_run_ids() if i != run_id])


def curves(snaps: list[Snapshot], opts: figures.CurveOptions) -> None:
    sources = [(s.label, s.history) for s in snaps]
    st.plotly_chart(figures.curves_figure(sources, opts, title="Return per episode"), key="curve-return")
    left, right = st.columns(2)
    for col, metric in ((left, "length"), (right, "entropy")):
        fig = figures.curves_figure(sources, figures.CurveOptions(**{**opts.__dict__, "metric": metric}))
        col.plotly_chart(fig, key=f"curve-{metric}")


def pictures(snaps: list[Snapshot]) -> None:
    """V + π arrows + greedy path, Q triangles and visits for up to three runs, one colour scale."""
    shown = snaps[:3]
    seed_choice = st.radio("Q-table of", ("mean over seeds", "first seed"), horizontal=True, key="pic-seed")
    pics = []
    for s in shown:
        q = s.q.mean(axis=0) if seed_choice == "mean over seeds" else s.q[0]
        pics.append(figures.agent_picture(s.mdp, q, s.visits.sum(axis=0), soft=s.config.uses_beta, beta=s.hyper.beta))
    v_range, q_range = figures.shared_range(pics, "v"), figures.shared_range(pics, "q")
    if any(s.config.uses_beta for s in shown):
        st.caption("Soft agents are drawn in reward units (Q/β, V = log Σ exp Q / β) on the same colour scale as hard ones.")
    draw = st.radio("Picture", PICTURES, horizontal=True, key="pic-kind", format_func=PICTURES.get)
    cols = st.columns(len(shown))
    for col, s, pic in zip(cols, shown, pics):
        col.plotly_chart(picture_figure(draw, s, pic, v_range, q_range), key=f"pic-{draw}-{s.run_id}")


# One picture kind at a time: drawing only what is shown keeps a refresh cheap.
PICTURES = {"v": "V(s) · π(a|s) · greedy path", "q": "Q(s, a) triangles", "visits": "state visits"}


def picture_figure(draw: str, s: Snapshot, pic: figures.AgentPicture, v_range, q_range):
    if draw == "v":
        return figures.value_figure(s.mdp, pic, title=s.label, zrange=v_range)
    if draw == "q":
        return figures.q_figure(s.mdp, pic, title=s.label, zrange=q_range)
    return figures.visits_figure(s.mdp, pic, title=s.label)


def live_view() -> None:
    """Everything that changes while runs train; polled about once a second."""
    lives = my_runs()
    snaps = [r.snapshot() for r in lives]
    if not snaps:
        st.info("No runs yet: pick algorithms in the sidebar and press Start, or run one of the study's figures.")
        return
    run_table(lives, snaps)
    curves(snaps, st.session_state.get("curve-opts", figures.CurveOptions()))
    preset_caption(snaps)
    pictures(snaps)
    if st.session_state.get("polling") and not any(s.status in ("running", "paused") for s in snaps):
        st.session_state["polling"] = False
        st.rerun(scope="app")  # stop polling: the next full run builds the fragment without a timer


def preset_caption(snaps: list[Snapshot]) -> None:
    """What the study reports beside what these runs measured (last 100 episodes, over seeds)."""
    name = st.session_state.get("preset")
    if name is None:
        return
    parts = []
    for s in snaps:
        h = s.history
        if h.n == 0:
            continue
        tail = h.returns[:, max(0, h.n - 100) : h.n].mean(axis=1)
        parts.append(f"{s.label}: {tail.mean():.1f} ± {tail.std(ddof=0):.1f}")
    st.caption(f"{PRESETS[name]['caption']} These runs measured, as mean return of the last 100 episodes "
               f"(mean ± std over seeds): " + "; ".join(parts) + ".")  # fmt: skip


def pick(items: list, key: str, where=st):
    """A selectbox over runs (or snapshots) by id: widget values must be plain, copyable data."""
    by_id = {item.run_id: item for item in items}
    chosen = where.selectbox("Run", list(by_id), format_func=lambda i: by_id[i].label, key=key)
    return by_id[chosen]


def tweak(lives: list[LiveRun]) -> None:
    """Change β, ε, α or the speed of a running run; applies from its next chunk."""
    live = pick(lives, "tweak-run")
    snap = live.snapshot()
    c1, c2, c3 = st.columns(3)
    beta = c1.number_input("β", 1e-3, 1e4, float(snap.hyper.beta), format="%.3f", key="tweak-beta",
                           disabled=not snap.config.uses_beta)  # fmt: skip
    eps = c2.slider("ε (constant from now)", 0.0, 1.0, float(snap.hyper.epsilon(snap.episodes_done)), 0.01, key="tweak-eps")
    alpha = c3.slider("α", 0.01, 1.0, float(snap.hyper.alpha), 0.01, key="tweak-alpha")
    throttle = st.select_slider("Speed (episodes/s)", ("max", 1, 2, 5, 10, 20, 50, 100, 200), key="tweak-speed",
                                value="max" if live.throttle is None else min((1, 2, 5, 10, 20, 50, 100, 200), key=lambda v: abs(v - live.throttle)))  # fmt: skip
    if st.button("Apply to the running run", key="tweak-apply"):
        changes = {"epsilon": eps, "alpha": alpha}
        if snap.config.uses_beta:
            changes["beta"] = beta
        try:
            live.set_params(**changes)
            live.set_throttle(None if throttle == "max" else float(throttle))
            st.success("Applied from the next chunk; the CSV's epsilon/beta/alpha columns record it per episode.")
        except (ConfigError, ValueError) as exc:
            st.error(str(exc))


def edit_world(lives: list[LiveRun]) -> None:
    """Change a cell of a running run's world: the agent re-routes, the exact solvers see it too."""
    live = pick(lives, "edit-run")
    snap = live.snapshot()
    if snap.mdp.grid is None:
        st.info("This env is not a grid world.")
        return
    rows, cols = snap.mdp.grid.shape
    c1, c2, c3, c4 = st.columns(4)
    row = c1.number_input("Row", 0, rows - 1, 2, key="edit-row")
    col = c2.number_input("Column", 0, cols - 1, min(6, cols - 1), key="edit-col")
    kind = c3.selectbox("Make it", EDIT_KINDS, index=EDIT_KINDS.index("cliff"), key="edit-kind")
    reward = c4.number_input("Reward (kind = reward)", -1000.0, 1000.0, -10.0, key="edit-reward")
    if st.button("Apply edit", key="edit-apply"):
        try:
            live.edit_cell(CellEdit(int(row * cols + col), kind, reward if kind == "reward" else None))
            st.success(f"Cell ({row}, {col}) becomes {kind} from the next chunk (world revision {snap.world_rev + 1}).")
        except (ValueError, EnvError) as exc:
            st.error(str(exc))


def watch(snaps: list[Snapshot]) -> None:
    """Play one episode of a learned policy, step by step, in the browser."""
    c1, c2, c3 = st.columns(3)
    snap = pick(snaps, "watch-run", c1)
    kind = c2.radio("Policy", ("greedy", "softmax"), horizontal=True, key="watch-kind")
    seed = c3.number_input("Episode seed", 0, 10_000, 0, key="watch-seed")
    if snap.mdp.grid is None:
        st.info("Watching needs a grid world.")
        return
    pic = figures.agent_picture(snap.mdp, snap.q[0], snap.visits[0], soft=snap.config.uses_beta, beta=snap.hyper.beta)
    pi = softmax_policy(snap.q[0]) if kind == "softmax" else greedy_policy(snap.q[0])
    episode = play(snap.mdp, pi, seed=int(seed), max_steps=300)
    base = figures.value_figure(snap.mdp, pic, title="")
    end = "reached the goal" if episode.terminated else "was cut at 300 steps"
    fig = figures.episode_animation(snap.mdp, base, episode.states,
                                    title=f"{snap.label}, seed 0: return {episode.total_return:g} in {len(episode.actions)} steps, {end}")  # fmt: skip
    st.plotly_chart(fig, key="watch-fig")


def exact_check(snaps: list[Snapshot]) -> None:
    """The learner beside the exact solution of its (possibly edited) world."""
    snap = pick(snaps, "exact-run")
    method = "soft" if snap.config.uses_beta else "hard"
    try:
        sol = solve(snap.mdp, method, beta=snap.hyper.beta, gamma=snap.hyper.gamma)
    except ValueError as exc:
        st.error(str(exc))
        return
    learned = figures.agent_picture(snap.mdp, snap.q.mean(axis=0), snap.visits.sum(0), soft=snap.config.uses_beta, beta=snap.hyper.beta)
    exact = figures.agent_picture(snap.mdp, sol.q, snap.visits.sum(0), soft=method == "soft", beta=snap.hyper.beta)
    gap = np.nanmax(np.abs(learned.v - exact.v))
    ev_learned, ev_exact = evaluate(snap.mdp, learned.pi), evaluate(snap.mdp, exact.pi)
    fmt = lambda x: "never ends" if x is None else f"{x:.1f}"  # noqa: E731
    st.caption(f"Exact {method} solution (β = {snap.hyper.beta:g}, γ = {snap.hyper.gamma:g}): expected return "
               f"{fmt(ev_exact.expected_return)} in {fmt(ev_exact.expected_length)} steps; the learned policy "
               f"(mean Q over seeds): {fmt(ev_learned.expected_return)} in {fmt(ev_learned.expected_length)} steps. "
               f"Largest |V_learned − V_exact| = {gap:.2f} (reward units).")  # fmt: skip
    zr = figures.shared_range([learned, exact], "v")
    c1, c2 = st.columns(2)
    c1.plotly_chart(figures.value_figure(snap.mdp, learned, title="learned", zrange=zr), key="exact-learned")
    c2.plotly_chart(figures.value_figure(snap.mdp, exact, title=f"exact ({method})", zrange=zr), key="exact-exact")


def export(lives: list[LiveRun]) -> None:
    """Episodes and Q-table CSVs of the chosen runs, in the CLI's contract format."""
    by_id = {r.run_id: r for r in lives}
    ids = st.multiselect("Runs", list(by_id), default=list(by_id), format_func=lambda i: by_id[i].label, key="export-runs")
    chosen = [by_id[i] for i in ids]
    c1, c2 = st.columns(2)
    c1.download_button("Download episodes CSV", data=lambda: episodes_csv(chosen), file_name="episodes.csv",
                       mime="text/csv", key="dl-episodes", disabled=not chosen, on_click="ignore")  # fmt: skip
    c2.download_button("Download Q-table CSV", data=lambda: q_csv(chosen), file_name="qtable.csv",
                       mime="text/csv", key="dl-q", disabled=not chosen, on_click="ignore")  # fmt: skip


def episodes_csv(lives: list[LiveRun]) -> str:
    tables = [r.snapshot().episode_table() for r in lives]
    return to_csv_text(EPISODE_COLUMNS, concat(tables, EPISODE_COLUMNS))


def q_csv(lives: list[LiveRun]) -> str:
    return to_csv_text(Q_COLUMNS, concat([r.snapshot().q_table() for r in lives], Q_COLUMNS))


menu.page("app.py")
st.title("Standard vs soft Q-learning, trained live")
st.caption("Soft (maximum-entropy) Q-learning is inference in a graphical model where "
           "p(optimal | s, a) ∝ exp(β·r): β, the reward scale, is an inverse temperature.")  # fmt: skip
new_runs_form()
if "error" in st.session_state:
    st.error(st.session_state.pop("error"))
if problem := state.store_problem():
    st.warning(f"Runs are not being saved: {problem}")
lives = my_runs()
active = any(r.status in ("running", "paused") for r in lives)
st.session_state["polling"] = active
with st.expander("Curve options", expanded=False):
    st.session_state["curve-opts"] = widgets.curve_options("train")
st.fragment(run_every=1.0 if active else None)(live_view)()
if lives:
    with st.expander("Tweak a running run (β, ε, α, speed)"):
        tweak(lives)
    with st.expander("Edit the world while it learns"):
        edit_world(lives)
    snaps = [r.snapshot() for r in lives]
    with st.expander("Watch the agent"):
        watch(snaps)
    with st.expander("Check against the exact solution"):
        exact_check(snaps)
    with st.expander("Export CSV", expanded=True):
        export(lives)
