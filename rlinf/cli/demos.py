"""``rlinf demos …`` and ``rlinf irl …``: demonstrations kept, exported, imported, and measured
headless (how rational the play was, and what reward it pursued)."""

from __future__ import annotations

import argparse
import json
import math
import time

import numpy as np

from rlinf.core.config import ConfigError
from rlinf.core.demos import DEMO_COLUMNS, Demos, check
from rlinf.core.errors import NotFound
from rlinf.core.mdp import TabularMDP, compile_env
from rlinf.store.export import to_csv_text, write_csv

IRL_COLUMNS = ("state", "row", "col", "reward", "entries", "identified")
"""irl --out: reward (nats) for entering each cell; entries: demonstrated steps that entered it;
identified: whether any did (elsewhere the reward is the prior's, not the data's)."""
"""``irl --out``: one row per state; ``row``/``col`` −1 off-grid; ``reward`` in nats for entering it."""


def add_commands(sub) -> None:
    """Register ``demos`` and ``irl`` on the top-level subparsers."""
    p = sub.add_parser(
        "demos",
        help="demonstrations: list, export, import stored sets; fit how rational a set's play was",
        description=f"Demonstration sets in the run store ($RLINF_DB); CSV columns {','.join(DEMO_COLUMNS)}.",
    )
    actions = p.add_subparsers(dest="action", required=True, metavar="ACTION")
    lst = actions.add_parser("list", help="every stored demonstration set, oldest first")
    lst.add_argument("--json", action="store_true", help="one JSON object per line")
    lst.set_defaults(handler=_list)
    export = actions.add_parser("export", help="write stored sets as one demonstrations CSV")
    export.add_argument("demo_ids", nargs="+", metavar="ID")
    export.add_argument("--out", required=True, help="CSV to write")
    export.set_defaults(handler=_export)
    imp = actions.add_parser("import", help="store the sets of a demonstrations CSV (checked against --env)")
    imp.add_argument("file", metavar="FILE")
    imp.add_argument("--env", required=True, help="the world the steps were played in, e.g. CliffWalking-v1")
    imp.set_defaults(handler=_import)
    fit = actions.add_parser(
        "fit",
        help="fit β of the soft-optimal model and ε of the ε-greedy model to a demonstrations CSV",
        description="All steps of FILE are one demonstration; see README 'Play the cliff' for the models.",
    )
    _file_flags(fit)
    fit.add_argument("--json", action="store_true", help="print one JSON object instead of the verdict")
    fit.set_defaults(handler=_fit)
    irl = sub.add_parser(
        "irl",
        help="maximum causal entropy IRL: the reward a demonstrations CSV pursued",
        description=f"Writes --out with columns {','.join(IRL_COLUMNS)} (reward in nats for entering the cell; "
        "identified false where the demonstrations never enter it: there the reward is the prior's).",
    )
    _file_flags(irl)
    irl.add_argument("--out", required=True, help="reward CSV to write")
    irl.add_argument(
        "--features", choices=("cells", "kinds"), default="cells", help="one-hot cells (default) or cell kinds"
    )
    irl.add_argument("--l2", type=float, default=0.01, help="weight of the Gaussian prior on the reward (default 0.01)")
    irl.add_argument("--json", action="store_true", help="also print the demonstrations' log-likelihood as JSON")
    irl.set_defaults(handler=_irl)


def _file_flags(p: argparse.ArgumentParser) -> None:
    p.add_argument("file", metavar="FILE", help="demonstrations CSV")
    p.add_argument("--env", required=True, help="the world the steps were played in, e.g. CliffWalking-v1")
    p.add_argument("--gamma", type=float, default=0.95, help="discount of the soft and hard solutions (default 0.95)")


def _demo_store():
    from rlinf.store import catalog
    from rlinf.store.demos import DemoStore

    return DemoStore(catalog.open_store())


def _checked_file(args: argparse.Namespace) -> tuple[TabularMDP, Demos]:
    from rlinf.store.demos import read_demos_csv

    mdp = compile_env(args.env)
    return mdp, check(mdp, read_demos_csv(args.file))


def _list(args: argparse.Namespace) -> int:
    records = _demo_store().list_sets(None, everyone=True)
    for r in records:
        row = {
            "demo_id": r.demo_id,
            "env": r.env,
            "owner": "browser" if r.owner else "cli",
            "episodes": r.episodes,
            "steps": r.steps,
            "created": time.strftime("%Y-%m-%d %H:%M:%S", time.localtime(r.created)),
        }
        print(json.dumps(row) if args.json else "  ".join(str(v) for v in row.values()))
    if not records and not args.json:
        print("no demonstration sets stored")
    return 0


def _export(args: argparse.Namespace) -> int:
    store = _demo_store()
    tables = []
    for demo_id in dict.fromkeys(args.demo_ids):
        try:
            tables.append(store.get(demo_id)[1].table())
        except KeyError as exc:
            raise NotFound(exc.args[0]) from None
    table = {c: np.concatenate([t[c] for t in tables]) for c in DEMO_COLUMNS}
    write_csv(args.out, to_csv_text(DEMO_COLUMNS, table))
    print(f"wrote {len(tables)} demonstration set(s), {len(table['t'])} steps, to {args.out}")
    return 0


def _import(args: argparse.Namespace) -> int:
    mdp, demos = _checked_file(args)
    ids = _demo_store().import_sets(demos, mdp.env_id, None)
    print(f"imported {len(ids)} demonstration set(s): {', '.join(ids)}")
    return 0


def _fit(args: argparse.Namespace) -> int:
    from rlinf.study.rationality import compare

    mdp, demos = _checked_file(args)
    _check_gamma(args.gamma)
    c = compare(mdp, demos, args.gamma)
    if not args.json:
        print(c.verdict())
        return 0
    s, e, first = c.soft, c.eps["split"], c.eps["first"]
    out = {
        "env": mdp.env_id,
        "gamma": c.gamma,
        "n_steps": c.n_steps,
        "n_episodes": c.n_episodes,
        "beta": s.beta,
        "beta_low": s.beta_low,
        "beta_high": s.beta_high,
        "beta_low_open": s.low_open,
        "beta_high_open": s.high_open,
        "beta_is": "argmax of the exact profile",
        "beta_flat": s.flat,
        "beta_flat_low": s.flat_low,
        "beta_flat_high": s.flat_high,
        "beta_flat_words": s.flat_words(),
        "loglik": s.loglik,
        "loglik_per_step": s.loglik_per_step,
        "eps": e.eps,
        "eps_greedy_loglik": e.loglik,
        "eps_greedy_loglik_per_step": e.loglik_per_step,
        "eps_first": first.eps,
        "eps_greedy_first_loglik_per_step": first.loglik_per_step,
        "replication": c.replication.as_dict(),
        "winner": c.winner(),
        "verdict": c.verdict(),
    }
    print(json.dumps(_finite(out)))
    return 0


def _irl(args: argparse.Namespace) -> int:
    from rlinf.store.export import writable_target
    from rlinf.study import irl

    mdp, demos = _checked_file(args)
    _check_gamma(args.gamma, below_one=True)
    writable_target(args.out)
    result = irl.fit(mdp, demos, features=args.features, gamma=args.gamma, l2=args.l2)
    states = np.arange(mdp.n_states)
    row, col = np.divmod(states, mdp.grid.shape[1]) if mdp.grid is not None else (np.full(mdp.n_states, -1),) * 2
    entered = irl.entries(mdp, demos)
    columns = {"state": states, "row": row, "col": col, "reward": result.reward}
    columns |= {"entries": entered, "identified": np.where(entered > 0, "true", "false")}
    write_csv(args.out, to_csv_text(IRL_COLUMNS, columns))
    if args.json:
        out = {
            "env": mdp.env_id,
            "features": result.features,
            "gamma": result.gamma,
            "l2": result.l2,
            "n_steps": result.n_steps,
            "loglik": result.loglik,
            "loglik_per_step": result.loglik_per_step,
            "iterations": result.iterations,
            "converged": result.converged,
            "theta": dict(zip(result.feature_names, result.theta.tolist())) if args.features == "kinds" else None,
            "not_identified": int((entered == 0).sum()),
        }
        print(json.dumps(out))
    else:
        print(f"wrote the reward of {mdp.n_states} states to {args.out} ({result.loglik_per_step:.4f} nats per step)")
    return 0


def _finite(value):
    """``value`` with every non-finite float as None (JSON has no Infinity or NaN)."""
    if isinstance(value, dict):
        return {k: _finite(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_finite(v) for v in value]
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def _check_gamma(gamma: float, *, below_one: bool = False) -> None:
    if not (0 <= gamma < 1 if below_one else 0 <= gamma <= 1):
        raise ConfigError(f"--gamma must be in [0, {'1)' if below_one else '1]'}, got {gamma}")
