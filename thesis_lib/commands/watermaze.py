"""``thesis watermaze --env ENV --seed S --out DIR [--train-steps N] [--max-steps N] [--json]``.

Chapter 6's water-maze task (section 6.4, figure 6.5): a training exploration, then a
trial from each of ENV's ``starts`` (and a larger set of starts); see
:func:`thesis_lib.experiments.ch6.water_maze`.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

from thesis_lib.cli import add_common, print_json, progress_enabled, subparser
from thesis_lib.errors import UsageError


def register(sub) -> None:
    p = subparser(sub, "watermaze",
                  "the chapter 6 water-maze task: training exploration (default 120 steps), "
                  "then a trial from each of ENV's starts; writes watermaze.json, trials.csv "
                  "and traces/ in DIR",
                  "thesis watermaze --env watermaze --seed 1 --out data/derived/ch6/watermaze")
    p.add_argument("--env", required=True, metavar="ENV",
                   help="a bundled environment's name or a file with 'goal' and 'starts'")
    p.add_argument("--seed", type=int, required=True, metavar="S")
    p.add_argument("--out", required=True, metavar="DIR")
    p.add_argument("--train-steps", type=int, default=120, metavar="N",
                   help="time steps of training exploration (default 120, section 6.4)")
    p.add_argument("--max-steps", type=int, default=60, metavar="N",
                   help="a test trial ends unreached after N steps (default 60)")
    p.add_argument("--extra-starts", type=int, default=24, metavar="N",
                   help="further test starts spread round the room (default 24; 0: none)")
    p.add_argument("--train-start", default="goal", metavar="K|goal",
                   help="where training begins: under the camera (goal, default) or start K")
    p.add_argument("--figures", metavar="DIR", default=None,
                   help="also draw figures 6.3 and 6.5 into DIR")
    from thesis_lib.commands.simulate import world_options

    world_options(p)
    add_common(p)
    p.set_defaults(func=_run)


def _run(args) -> int:
    from thesis_lib.commands.simulate import world_of
    from thesis_lib.experiments import ch6
    from thesis_lib.outputs import check_dir

    check_dir(args.out)
    check_dir(args.figures, "--figures")

    if args.train_steps < 1:
        raise UsageError("must be at least 1", field="--train-steps")
    if args.max_steps < 1:
        raise UsageError("must be at least 1", field="--max-steps")
    if args.extra_starts < 0:
        raise UsageError("must not be negative", field="--extra-starts")
    params = ch6.WaterMazeParams(train_steps=args.train_steps, max_steps=args.max_steps,
                                 extra_starts=args.extra_starts,
                                 train_at_goal=args.train_start == "goal",
                                 world=world_of(args))
    if args.train_start != "goal":
        try:
            k = int(args.train_start)
        except ValueError:
            raise UsageError("expected 'goal' or a start index", field="--train-start") from None
        params = dataclasses.replace(params, train_start_index=k)
    summary = ch6.water_maze(args.env, args.seed, args.out, params,
                             progress=progress_enabled(args), extra=args.extra_starts > 0)
    if args.figures:
        from thesis_lib.figures import ch6 as figs
        from thesis_lib.plotting import save_figure
        from thesis_lib.world import load_environment

        env = load_environment(args.env)
        fig, _ = figs.water_maze_trajectories(summary, env)
        save_figure(fig, Path(args.figures) / "fig6_5_watermaze.png")
        if summary.get("recall_example"):
            fig, _ = figs.pattern_completion(summary["recall_example"], env)
            save_figure(fig, Path(args.figures) / "fig6_3_pattern_completion.png")
    keys = ("trials", "reached", "mean_steps", "sd_steps")
    out = {k: summary[k] for k in keys}
    out.update({"extra_reached": summary["extra"]["reached"],
                "extra_trials": summary["extra"]["trials"],
                "units_trained": summary["units_trained"], "checks": summary["checks"]})
    if args.json:
        print_json(out)
    elif not args.quiet:
        for t in summary["trials"]:
            print(f"start {t['start']}: {'reached' if t['reached'] else 'not reached'} "
                  f"after {t['steps']} steps")
        ms = summary["mean_steps"]
        print(f"reached {summary['reached']} of {len(summary['trials'])}"
              + ("" if ms is None else f", {ms:.1f} +- {summary['sd_steps']:.1f} steps")
              + f" (thesis: 6 of 6, 14.7 +- 7.0); extra starts: "
                f"{summary['extra']['reached']} of {summary['extra']['trials']}")
        ck = summary["checks"]
        print(f"reached by a goal-directed move: {ck['reached_by_goal_directed_move']} "
              f"({ck['reached_in_search']} in the search round the recalled goal); "
              f"first recalled goal within 0.2 m: {ck['recalled_goal_within_0_2m']} of "
              f"{ck['trials_recalling_a_goal']}; locked angle within 11.25 deg: "
              f"{ck['locked_angle_within_11_25deg']} of {ck['trials_locking_an_angle']}")
    return 0
