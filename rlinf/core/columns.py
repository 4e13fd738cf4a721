"""The episodes-CSV and Q-table-CSV columns: the shape of a training record (a public contract,
written by rlinf.store.export; keep them stable)."""

EPISODE_COLUMNS = (
    "run_id",
    "env",
    "algo",
    "seed",
    "episode",
    "return",
    "length",
    "truncated",
    "epsilon",
    "beta",
    "alpha",
    "gamma",
    "entropy",
    "world_rev",
)
"""``return`` is the undiscounted sum of the env's rewards; ``beta`` is empty without one;
``entropy`` is the mean entropy (nats) of the policy without exploration along the episode;
``world_rev`` counts the world edits in force (0 = the env as registered)."""
Q_COLUMNS = ("run_id", "seed", "state", "row", "col", "action", "q", "pi")
"""``q`` as learned (soft: the study's β-scaled units); ``pi`` the policy without exploration."""
