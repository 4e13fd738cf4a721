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

TEXT_COLUMNS = ("run_id", "env", "algo")
"""Episode columns written as text (strings in Parquet)."""
INTEGER_COLUMNS = ("seed", "episode", "length", "truncated", "world_rev")
"""Episode columns written as integers (int64 in Parquet and in the run store's reads)."""
NULLABLE_COLUMNS = ("beta",)
"""The one episode column that may be empty (a hard run has no β): an empty CSV cell, a Parquet null."""
