"""The words under the "Watch the solvers" pictures: what a sweep, the stored learner and its
gaps measure, built from the records (pure: data in, text out, so a test reads what is said)."""

from __future__ import annotations

import numpy as np

from rlinf.core.dp_steps import Record
from rlinf.store.learner import StoredLearner, episode_gaps
from rlinf.store.runstore import MAX_Q_SNAPSHOTS
from rlinf.viz.dp_figures import METHOD_NAMES

THRESHOLD = 1e-6
"""The convergence curve counts sweeps until the largest change is this small (reward units)."""
CONVENTIONS = {
    True: "as printed (the study's appendix code: no terminal masking, so V = log|A| at terminal cells such as "
    "the goal in the soft backups; first-index argmax for the hard arrows; no step cap)",
    False: "corrected (textbook: V = 0 at terminal cells, greedy ties split evenly)",
}
"""How the solvers (and a learner) treat the terminal value and greedy ties, by ``as_printed``."""


def headline(recs: dict[str, Record], world: str) -> str:
    """The page's answer in one sentence: how many sweeps each backup needs to settle here."""
    said = []
    for method, rec in recs.items():
        reached = rec.sweeps_to(THRESHOLD)
        name = {"hard": "value iteration", "soft": "soft value iteration", "posterior": "the exact posterior"}[method]
        said.append(f"{name} after {reached:,}" if reached is not None else f"{name} not in {rec.n_sweeps:,}")
    rec = next(iter(recs.values()))
    return (
        f"On {world} at β = {rec.beta:g}, γ = {rec.gamma:g}, the backups settle (largest change at most "
        f"{THRESHOLD:g}): " + ", ".join(said[:-1]) + f" and {said[-1]} sweeps."
    )


def sweep_caption(rec: Record, j: int) -> str:
    """Sweep ``j`` of one method: its largest change and how far it is from converging."""
    change = f"largest change {rec.residuals[j - 1]:.3g}" if j > 0 else "before the first sweep"
    reached = rec.sweeps_to(THRESHOLD)
    to = f"{reached} sweeps to {THRESHOLD:g}" if reached is not None else f"not at {THRESHOLD:g} in {rec.n_sweeps}"
    end = f"converged at sweep {rec.n_sweeps}" if rec.converged else f"not converged in {rec.n_sweeps} sweeps"
    return f"{change} · {to} · {end}"


def learner_caption(found: StoredLearner, episode: int, n_kept: int) -> str:
    """What the stored learner's picture is and which solver's scale and convention it shares."""
    if found.soft:
        ties = ""
    elif found.as_printed:
        ties = ": its greedy arrows, like value iteration's, go to the first maximising action (np.argmax)"
    else:
        ties = ": its greedy arrows, like value iteration's, split ties evenly"
    return (
        f"The run store keeps each seed's latest Q-table (after episode {found.episodes_done}) and the mean "
        f"Q over seeds after {n_kept} of the episodes (at most {MAX_Q_SNAPSHOTS}, early ones densest); "
        f"the Q after episode {episode} is set against every sweep, on the colour scale of "
        f"{METHOD_NAMES[found.matching_method]}. It learned at β = {found.beta:g} (as last saved), "
        f"γ = {found.gamma:g}; the solvers here use the β and γ chosen above. It was trained "
        f"{'as printed' if found.as_printed else 'corrected'}, and the solvers are solved the same way{ties}."
    )


def gap_caption(found: StoredLearner, gap: dict[str, np.ndarray], k: int) -> str:
    """The learner's gap to sweep ``k`` of each solver."""
    return (
        f"At sweep {k} (a method that converged sooner: its last), max_s |V_learner − V_k| over the cells "
        f"it stands in, the solvers {'as printed' if found.as_printed else 'corrected'} like the learner: "
        + ", ".join(f"{METHOD_NAMES[m]} {g[min(k, len(g) - 1)]:.3g}" for m, g in gap.items())
        + "."
    )


def approach_caption(
    found: StoredLearner, approach: dict[str, np.ndarray], other: dict[str, Record] | None, episode: int, i: int
) -> str:
    """The approach after one episode, measured in the learner's convention and, beside it, in the other."""

    def listed(g: dict) -> str:
        return ", ".join(f"{METHOD_NAMES[m]} {v[i]:.3g}" for m, v in g.items())

    text = (
        f"Mean Q over seeds after each kept episode against each solver's last sweep (its fixed point once "
        f"converged), solved like the learner, {CONVENTIONS[found.as_printed]}: Q-learning should approach value "
        f"iteration, soft Q soft VI. After episode {episode}: {listed(approach)}."
    )
    if other:
        flipped = {m: episode_gaps(found, r) for m, r in other.items()}
        text += (
            f" Against the solvers {CONVENTIONS[not found.as_printed]} instead: {listed(flipped)}; "
            "the difference is the convention's share of the gap."
        )
    return text
