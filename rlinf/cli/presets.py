"""``rlinf presets``: the study's figures as presets, trained and summarised."""

from __future__ import annotations

import argparse
import json

from rlinf.cli.common import warn_capped
from rlinf.core.config import AS_PRINTED_MAX_STEPS, TrainConfig


def add_presets(sub) -> None:
    p = sub.add_parser(
        "presets",
        help="the study's Fig. 3.4 / 3.5 presets: last-100 returns, corrected and as printed",
        description="Train each preset's agents (the study's settings, 1000 episodes) in both modes "
        "and print, per agent, the mean +- std over seeds of each seed's mean return over "
        "its last 100 episodes.",
    )
    p.add_argument(
        "--figure", choices=("3.4", "3.5"), action="append", help="a preset to measure (repeatable; default both)"
    )
    p.add_argument("--seeds", type=int, default=30, help="number of seeds K (default 30)")
    p.add_argument("--seed", type=int, default=0, help="first seed S (default 0)")
    p.add_argument(
        "--uncapped",
        action="store_true",
        help="measure the corrected mode without its 10,000-step cap (the as-printed safety cap instead)",
    )
    p.add_argument(
        "--json",
        action="store_true",
        help="print only JSON: per figure, mode and algorithm last100_mean, last100_std, capped_in_window",
    )
    p.set_defaults(handler=_presets)


def _presets(args: argparse.Namespace) -> int:
    from rlinf.study.presets import cap_note, preset_tail_stats

    TrainConfig(seeds=args.seeds, seed=args.seed).validate()
    out: dict = {"uncapped": args.uncapped, "figures": {}}
    for figure in args.figure or ("3.4", "3.5"):
        stats = preset_tail_stats(f"Fig. {figure}", seeds=args.seeds, seed=args.seed, uncapped=args.uncapped)
        modes = out["figures"].setdefault(figure, {"corrected": {}, "as_printed": {}})
        for s in stats:
            modes["as_printed" if s.as_printed else "corrected"][s.algo] = s.as_dict()
        if args.json:
            continue
        print(f"Fig. {figure}: mean return of the last 100 episodes, mean +- std over {args.seeds} seeds")
        for s in stats:
            capped = f" ({s.capped} episode(s) cut at the step cap)" if s.capped and not cap_note(s, None) else ""
            print(f"  {s.label:<32}{s.mean:>10.2f} +- {s.std:.2f}{capped}{cap_note(s, None)}")
            if s.as_printed or s.uncapped:
                warn_capped(args.command, s.capped, AS_PRINTED_MAX_STEPS)
        if any(cap_note(s, None) for s in stats):
            print("  (presets --uncapped measures the corrected mode without the cap)")
    if args.json:
        print(json.dumps(out))
    return 0
