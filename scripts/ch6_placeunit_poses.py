"""Chapter 6 diagnosis: the place-unit experiment with better poses than the EKF's (issue 17).

Runs ``thesis ch6 placeunits``'s experiment (the four visits of 6.4, one hippocampus) with
the map-maker given

- ``ekf``: the encoders' odometry and Lee and Recce's EKF (the pipeline's setting);
- ``ideal``: the true motion as odometry, the EKF still on (``PlaceUnitParams.ideal_odometry``);
- ``perfect``: the true motion and no EKF, i.e. the true poses;

and prints the counts the chapter 6 claims judge: units trained, the share of firing units
that fired only in the room that trained them, the silent share, the share active on both
visits to their room (each unit's training step left out), the units with more than one
field, and each visit's modes. Simulated data only; nothing in the pipeline imports it.

    python scripts/ch6_placeunit_poses.py --poses perfect --out /tmp/placeunits-perfect
"""

from __future__ import annotations

import argparse
import dataclasses
import sys


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--poses", choices=("ekf", "ideal", "perfect"), default="perfect")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--out", required=True, help="directory for the experiment's files")
    ap.add_argument("--steps", type=int, nargs=4, metavar=("A1", "B1", "A2", "B2"),
                    help="time steps of the four visits (default 6.4's 120 120 80 80)")
    args = ap.parse_args(argv)

    from thesis_lib.experiments import ch6

    params = ch6.PlaceUnitParams()
    if args.steps:
        params = dataclasses.replace(params, visits=tuple(
            (room, k, n) for (room, k, _), n in zip(params.visits, args.steps, strict=True)))
    if args.poses != "ekf":
        params = dataclasses.replace(params, ideal_odometry=True)
    if args.poses == "perfect":
        params = dataclasses.replace(params, control=dataclasses.replace(params.control,
                                                                         localise=False))
    s = ch6.place_unit_experiment(args.seed, args.out, params)
    b = s["by_training_room"]
    f = s["fields_apart_from_training_step"]
    modes = ", ".join(f"{v['room']} " + "/".join(str(v["modes"][m]) for m in
                                                 ("orientation", "exploration", "recall"))
                      for v in s["visits"])
    def share(key):
        return "none" if b.get(key) is None else f"{b[key]:.3f}"

    print(f"simulated; seed {args.seed}, poses {args.poses}: {s['trained']} units trained; "
          f"own room only {share('share_own_room_only')} of firing units; silent "
          f"{share('share_silent')}; active on both visits "
          f"{share('share_active_both_visits')}; more than one field {f['not_single']} of "
          f"{f['single'] + f['not_single']}; modes (orientation/exploration/recall) {modes}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
