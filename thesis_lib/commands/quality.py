"""``thesis quality MAP --env ENV [--json]``: Lee and Recce's map quality (4.5.6) and more."""

from __future__ import annotations

from thesis_lib.cli import add_common, print_json, subparser


def register(sub) -> None:
    p = subparser(sub, "quality",
                  "score a map against a room: Lee and Recce's map quality (4.5.6), Chamfer "
                  "distances, occupied-cell precision and recall, spurious obstacle cells",
                  "thesis quality map.json --env walls --json")
    p.add_argument("map", metavar="MAP", help="a map file (thesis map ... --out MAP)")
    p.add_argument("--env", required=True, metavar="ENV",
                   help="a bundled environment's name or an environment file")
    add_common(p)
    p.set_defaults(func=_run)


def _run(args) -> int:
    from thesis_lib import world
    from thesis_lib.mapping import quality
    from thesis_lib.mapping.mapfile import load_map
    env = world.load_environment(args.env)
    result = quality.assess(load_map(args.map), env)
    if args.json:
        print_json(result)
        return 0
    if args.quiet:
        return 0

    def metres(v):
        return "n/a (no features)" if v is None else f"{v:.3f} m"

    prec = result["occupied_precision"]
    print(f"{args.map} against {env.name}:")
    print(f"  map quality: {result['quality']:.3f} ({result['succeeded']} of "
          f"{result['journeys']} test journeys)")
    print(f"  Chamfer true->map: {metres(result['chamfer_true_to_map'])}, "
          f"map->true: {metres(result['chamfer_map_to_true'])}")
    print(f"  occupied cells: precision {'n/a' if prec is None else f'{prec:.3f}'}, "
          f"recall {result['occupied_recall']:.3f}; spurious obstacle cells: "
          f"{result['spurious_obstacle_cells']}")
    return 0
