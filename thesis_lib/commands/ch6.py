"""``thesis ch6 quality|placeunits|consistency --out DIR --seed S``: chapter 6's other
experiments.

``quality``: map quality with and without the simulated hippocampus over 10 runs in
``columns`` (figure 6.6); ``placeunits``: place units over four visits to two rooms
(figure 6.7); ``consistency``: two perfect-pose runs in one room per seed, place units
trained on one and scored on the other (issue 17). See :mod:`thesis_lib.experiments.ch6`.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

from thesis_lib.cli import add_common, print_json, progress_enabled, subparser
from thesis_lib.errors import UsageError


def register(sub) -> None:
    p = subparser(sub, "ch6", "chapter 6's experiments: map quality with and without the "
                  "hippocampus (figure 6.6) and place units in two rooms (figure 6.7)",
                  "thesis ch6 placeunits --out data/derived/ch6/placeunits --seed 1")
    s = p.add_subparsers(dest="ch6_command", metavar="SUBCOMMAND")
    q = subparser(s, "quality", "map quality against time with and without the simulated "
                  "hippocampus, 10 consecutive runs (6.4, figure 6.6); writes quality.csv, "
                  "quality_stats.csv, quality.json and traces/",
                  "thesis ch6 quality --out data/derived/ch6/quality --seed 1")
    q.add_argument("--env", default="columns", metavar="ENV",
                   help="the room (default columns, as in 6.4)")
    q.add_argument("--runs", type=int, default=10, metavar="N", help="runs (default 10)")
    q.add_argument("--steps", type=int, default=60, metavar="N",
                   help="time steps per run (default 60)")
    _common(q)
    q.set_defaults(func=_quality)
    u = subparser(s, "placeunits", "place units over room-a 120, room-b 120, room-a 80, "
                  "room-b 80 steps (6.4, figure 6.7); writes placeunits.json, units.csv, "
                  "ratemaps.json and traces/",
                  "thesis ch6 placeunits --out data/derived/ch6/placeunits --seed 1")
    u.add_argument("--steps", type=int, nargs=4, default=None, metavar="N",
                   help="steps of the four visits (default 120 120 80 80)")
    u.add_argument("--bin", type=float, default=0.3, metavar="M",
                   help="firing-rate map bin size in metres (default 0.3)")
    _common(u)
    u.set_defaults(func=_placeunits)
    c = subparser(s, "consistency", "does the map-maker draw one room the same way twice? "
                  "Two perfect-pose runs per seed: place units trained on the first, scored "
                  "on the second, at the correct and at wrong angles, and against another "
                  "room's units (issue 17); writes consistency.json and seed-S/",
                  "thesis ch6 consistency --out data/derived/ch6/consistency --seed 1")
    c.add_argument("--repeats", type=int, default=4, metavar="N",
                   help="seeds S .. S+N-1 (default 4)")
    c.add_argument("--steps", type=int, default=120, metavar="N",
                   help="steps of each run (default 120, as the training of 6.4)")
    _common(c)
    c.set_defaults(func=_consistency)
    p.set_defaults(func=lambda a: (p.print_help(), 2)[1])


def _common(p) -> None:
    p.add_argument("--out", required=True, metavar="DIR")
    p.add_argument("--seed", type=int, required=True, metavar="S")
    p.add_argument("--figures", metavar="DIR", default=None, help="also draw the figure")
    from thesis_lib.commands.simulate import world_options

    world_options(p)
    add_common(p)


def _quality(args) -> int:
    from thesis_lib.experiments import ch6
    from thesis_lib.outputs import check_dir

    check_dir(args.out)
    check_dir(args.figures, "--figures")

    if args.runs < 2:
        raise UsageError("a paired test needs at least 2 runs", field="--runs")
    if args.steps < 1:
        raise UsageError("must be at least 1", field="--steps")
    from thesis_lib.commands.simulate import world_of

    params = ch6.QualityExperimentParams(environment=args.env, runs=args.runs,
                                         steps=args.steps, world=world_of(args))
    summary = ch6.quality_experiment(args.seed, args.out, params,
                                     progress=progress_enabled(args))
    if args.figures:
        from thesis_lib.figures import ch6 as figs
        from thesis_lib.plotting import save_figure

        fig, _ = figs.quality_with_without(summary)
        save_figure(fig, Path(args.figures) / "fig6_6_quality.png")
    out = {k: summary[k] for k in ("runs", "steps", "units_trained", "early_mean_difference",
                                   "late_mean_difference", "significant_steps")}
    if args.json:
        print_json(out)
    elif not args.quiet:
        print(f"{args.runs} runs of {args.steps} steps; units trained: "
              f"{summary['units_trained']}")
        print(f"mean quality difference (with - without): first {summary['early_steps']} "
              f"steps {summary['early_mean_difference']:+.3f}, last "
              f"{summary['early_steps']} {summary['late_mean_difference']:+.3f}")
        print(f"steps with p < 0.05: {summary['significant_steps']}")
    return 0


def _placeunits(args) -> int:
    from thesis_lib.experiments import ch6
    from thesis_lib.outputs import check_dir

    check_dir(args.out)
    check_dir(args.figures, "--figures")

    from thesis_lib.commands.simulate import world_of

    params = ch6.PlaceUnitParams(bin_size=args.bin, world=world_of(args))
    if args.bin <= 0:
        raise UsageError("must be positive", field="--bin")
    if args.steps is not None:
        if min(args.steps) < 1:
            raise UsageError("must be at least 1", field="--steps")
        visits = tuple((room, k, n) for (room, k, _), n in zip(params.visits, args.steps,
                                                               strict=True))
        params = dataclasses.replace(params, visits=visits)
    summary = ch6.place_unit_experiment(args.seed, args.out, params,
                                        progress=progress_enabled(args))
    if args.figures:
        from thesis_lib.figures import ch6 as figs
        from thesis_lib.jsonio import load_json
        from thesis_lib.plotting import save_figure
        from thesis_lib.world import load_environment

        maps = load_json(Path(args.out) / "ratemaps.json")
        envs = {r: load_environment(r) for r in summary["rooms"]}
        fig, _ = figs.rate_maps(maps, envs)
        save_figure(fig, Path(args.figures) / "fig6_7_ratemaps.png")
    keys = ("trained", "only_a", "only_b", "both", "silent", "active_both_visits",
            "single_location", "not_single_location")
    out = {k: summary[k] for k in keys}
    out["population_vector_correlation"] = summary["population_vector_correlation"]
    out["by_training_room"] = {k: v for k, v in summary["by_training_room"].items()
                               if k != "rooms"}
    if args.json:
        print_json(out)
    elif not args.quiet:
        th = summary["thesis"]
        print(f"trained {summary['trained']} (thesis {th['trained']}); only A "
              f"{summary['only_a']} ({th['only_a']}), only B {summary['only_b']} "
              f"({th['only_b']}), both {summary['both']} ({th['both']}), silent "
              f"{summary['silent']}")
        bt = summary["by_training_room"]
        print(f"by training room: {bt['own_room_only']} of {bt['firing']} firing units fired "
              f"only in their own room, {bt['other_room_only']} only in the other, "
              f"{bt['both']} in both; {bt['silent']} silent")
        print(f"active on both visits {summary['active_both_visits']} "
              f"({th['active_both_visits']}); not a single location "
              f"{summary['not_single_location']} ({th['not_single_location']})")
    return 0


def _consistency(args) -> int:
    from thesis_lib.experiments import ch6
    from thesis_lib.outputs import check_dir

    check_dir(args.out)
    if args.figures:
        raise UsageError("consistency draws no figure", field="--figures")
    if args.repeats < 1:
        raise UsageError("must be at least 1", field="--repeats")
    if args.steps < 1:
        raise UsageError("must be at least 1", field="--steps")
    from thesis_lib.commands.simulate import world_of

    params = ch6.ConsistencyParams(steps=args.steps, world=world_of(args))
    summary = ch6.consistency_experiment(args.seed, args.repeats, args.out, params,
                                         progress=progress_enabled(args))
    rows = [{k: r[k] for k in ("seed", "units", "scored_steps", "median_nearest_score",
                               "share_nearest_wrong_angle_below", "share_wrong_room_below",
                               "share_wrong_angle_below")} for r in summary["seeds"]]
    if args.json:
        print_json({"room": summary["room"], "other_room": summary["other_room"],
                    "seeds": rows})
    elif not args.quiet:
        for r in rows:
            print(f"seed {r['seed']}: {r['units']} units; median score of the nearest unit "
                  f"{r['median_nearest_score']:.2f}; wrong angle <= 0.6 in "
                  f"{100 * r['share_nearest_wrong_angle_below']:.0f}% of "
                  f"{r['scored_steps']} steps, wrong room in "
                  f"{100 * r['share_wrong_room_below']:.0f}%")
    return 0
