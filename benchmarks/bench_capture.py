"""How long runs take: simulated, and captured through the virtual ARNE (pty and TCP),
clean and with faults; and the largest fault rates at which a capture still completes.

Prints figures; asserts nothing (speeds belong here, not in the tests).
"""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))

from test_capture import virtual_arne  # noqa: E402

from thesis_lib import world  # noqa: E402
from thesis_lib.robot.capture import capture  # noqa: E402
from thesis_lib.robot.link import LinkParams  # noqa: E402
from thesis_lib.robot.runs import simulate_run  # noqa: E402

STEPS = 100


def main() -> None:
    env = world.load_environment("walls")
    tmp = Path(tempfile.mkdtemp(prefix="bench-capture-"))
    t = time.perf_counter()
    simulate_run(env, 0, STEPS, 0, tmp / "sim.jsonl")
    print(f"simulate run, {STEPS} steps: {time.perf_counter() - t:.2f} s")
    fast = LinkParams(timeout=0.4, work_allowance=0.0, reconnect_timeout=10.0)
    for listen in ("pty", "tcp://127.0.0.1:0"):
        for faults in ("", "drop=0.05,corrupt=0.05,delay=0.2,disconnect=200"):
            with virtual_arne(listen=listen, faults=faults) as url:
                t = time.perf_counter()
                r = capture(url, tmp / "cap.jsonl", STEPS, params=fast, force=True,
                            odometry=env.starts[0], environment="walls")
                dt = time.perf_counter() - t
            print(f"capture {STEPS} steps over {listen:<17} faults [{faults or 'none'}]: "
                  f"{dt:6.2f} s, {r['reason']}, link {r['link']}")
    steps = 20
    for rate in (0.1, 0.2, 0.3, 0.4, 0.5):
        faults = f"drop={rate},corrupt={rate},disconnect=150"
        with virtual_arne(listen="tcp://127.0.0.1:0", faults=faults) as url:
            t = time.perf_counter()
            r = capture(url, tmp / "f.jsonl", steps, force=True,
                        params=LinkParams(timeout=0.2, work_allowance=0.0, attempts=30,
                                          reconnect_timeout=10.0),
                        odometry=env.starts[0], environment="walls")
            dt = time.perf_counter() - t
        print(f"{steps} steps with {faults}: {r['reason']} in {dt:.1f} s "
              f"({r['link']['retries']} retries)")
    # power cycles: a reset during a scan is taken again; with a motion unanswered the
    # capture stops (docs/arne-link.md, "After a BOOT"); never a silent wrong trace
    for reset in (97, 200, 400):
        faults = f"reset={reset}"
        with virtual_arne(listen="tcp://127.0.0.1:0", faults=faults) as url:
            t = time.perf_counter()
            r = capture(url, tmp / "r.jsonl", STEPS, params=fast, force=True,
                        odometry=env.starts[0], environment="walls")
            dt = time.perf_counter() - t
        print(f"{STEPS} steps with {faults}: {r['reason']} after {r['steps']} scans in "
              f"{dt:.1f} s ({r['link']['resets']} reboots seen, {r['link']['checks']} "
              f"checks){': ' + r['message'] if r['message'] else ''}")


if __name__ == "__main__":
    main()
