"""Resuming a stored run: which statuses can be continued, and the TrainingRun rebuilt exactly as
it was after its last saved chunk (config, world edits, tweaks, Q/RNG/visit state, rows), so
training it further yields the rows it would have made had it never stopped.
"""

from __future__ import annotations

from dataclasses import replace

from rlinf.core.algorithms import AgentState
from rlinf.core.config import TWEAK_FIELDS, tweak_fields
from rlinf.core.training import TrainingRun, build_mdp, hyper_of
from rlinf.store.catalog import LibraryError, edited_config, get_record, load_histories
from rlinf.store.runstore import RunStore

CONTINUABLE = ("interrupted", "stopped", "error")
"""Statuses a stored run can be continued from (an ``error`` run, e.g. a locked store or a full
disk, still has a consistent last chunk; :func:`restore_run` checks that it does)."""


def restore_run(store: RunStore, run_id: str) -> TrainingRun:
    """Rebuild a stored run as it was after its last saved chunk, to train it further.

    Config, rows, Q/RNG/visit state and the parameter and world changes recorded as events give
    back exactly the TrainingRun that was training, so continuing yields the rows it would have made.
    """
    record = get_record(store, run_id)
    if record.status not in CONTINUABLE:
        raise LibraryError(
            f"run {run_id!r} is {record.status}: only {', '.join(CONTINUABLE[:-1])} or {CONTINUABLE[-1]} "
            "runs can be continued"
        )
    if record.episodes_done >= int(record.config["episodes"]):
        raise LibraryError(f"run {run_id!r} has already trained all its episodes")
    config, edits = edited_config(store, record)
    config.validate()
    state = store.load_state(run_id)
    if state is None:
        return TrainingRun.start(config, run_id)
    mdp = build_mdp(config)
    hyper = hyper_of(config, mdp)
    events = store.events(run_id)
    for event in events:
        if event.param in TWEAK_FIELDS:
            hyper = replace(hyper, **tweak_fields({event.param: event.value}))
    history = load_histories(store, [run_id])[run_id]
    n_seeds = len(config.seed_list)
    if history.n != state.episodes_done or history.n_seeds != n_seeds or state.q.shape[0] != n_seeds:
        raise LibraryError(
            f"run {run_id!r}: its stored rows ({history.n} episodes x {history.n_seeds} seeds) do not "
            f"match its saved state ({state.episodes_done} x {n_seeds}); it can be viewed, not continued"
        )
    if state.q.shape[1:] != (mdp.n_states, mdp.n_actions):
        raise LibraryError(f"run {run_id!r}: its stored Q-table does not fit {config.env}; it cannot be continued")
    agent = AgentState(q=state.q, rng=state.rng, visits=state.visits, episode=state.episodes_done)
    return TrainingRun(
        config=config,
        run_id=run_id,
        mdp=mdp,
        hyper=hyper,
        state=agent,
        history=history,
        world_rev=len(edits),
        events=events,
    )
