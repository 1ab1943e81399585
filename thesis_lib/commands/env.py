"""``thesis env list`` and ``thesis env show ENV [--png FILE]``."""

from __future__ import annotations

from thesis_lib.cli import add_common, print_json, subparser


def register(sub) -> None:
    p = subparser(sub, "env", "the bundled environments (rooms)", "thesis env show walls")
    s = p.add_subparsers(dest="env_command", metavar="SUBCOMMAND")
    ls = subparser(s, "list", "list the bundled environments: name and description",
                   "thesis env list")
    add_common(ls)
    ls.set_defaults(func=_list)
    sh = subparser(s, "show", "summarise an environment; with --png, draw it",
                   "thesis env show walls --png walls.png")
    sh.add_argument("env", metavar="ENV", help="a bundled environment's name or a file")
    sh.add_argument("--png", metavar="FILE", help="write a drawing of the room")
    sh.add_argument("--ideal", action="store_true", help="draw the ideal free-space map too")
    add_common(sh)
    sh.set_defaults(func=_show)
    register_render(s)
    p.set_defaults(func=lambda a: (p.print_help(), 2)[1])


def _list(args) -> int:
    from thesis_lib import world
    envs = [world.load_environment(n) for n in world.bundled_names()]
    if args.json:
        print_json({"environments": [{"name": e.name, "description": e.description}
                                     for e in envs]})
    elif not args.quiet:
        width = max((len(e.name) for e in envs), default=0)
        for e in envs:
            print(f"{e.name:<{width}}  {e.description}")
    return 0


def _show(args) -> int:
    from thesis_lib import world
    from thesis_lib.outputs import check_file

    check_file(args.png, "--png")
    env = world.load_environment(args.env)
    summary = env.summary()
    if args.png:
        from thesis_lib.plotting import draw_environment, save_figure

        fig, ax = draw_environment(env, ideal=args.ideal)
        ax.set_title(env.name)
        save_figure(fig, args.png)
        summary["png"] = args.png
    if args.json:
        print_json(summary | {"description": env.description})
    elif not args.quiet:
        print(f"{env.name}: {env.description}")
        for k, v in summary.items():
            if k != "name":
                print(f"  {k}: {v}")
    return 0


def register_render(s) -> None:
    """``thesis env render``: the pipeline's first stage (every room drawn, one table)."""
    r = subparser(s, "render", "draw every bundled environment and tabulate them",
                  "thesis env render --figures reports/figures/environments "
                  "--table data/derived/environments.csv")
    r.add_argument("--figures", required=True, metavar="DIR", help="folder for the PNGs")
    r.add_argument("--table", required=True, metavar="CSV", help="the summary table")
    add_common(r)
    r.set_defaults(func=_render)


def _render(args) -> int:
    from pathlib import Path

    import pandas as pd

    from thesis_lib import world
    from thesis_lib.outputs import check_dir, check_file
    from thesis_lib.plotting import draw_environment, save_figure

    check_dir(args.figures, "--figures")
    check_file(args.table, "--table")
    rows = []
    for name in world.bundled_names():
        env = world.load_environment(name)
        fig, ax = draw_environment(env, ideal=True)
        ax.set_title(f"{env.name} (ideal free-space map shaded)")
        save_figure(fig, Path(args.figures) / f"{name}.png")
        rows.append(env.summary())
    table = pd.DataFrame(rows)
    Path(args.table).parent.mkdir(parents=True, exist_ok=True)
    table.to_csv(args.table, index=False, lineterminator="\n")
    if args.json:
        print_json({"environments": len(rows), "table": args.table})
    elif not args.quiet:
        print(table.to_string(index=False))
    return 0
