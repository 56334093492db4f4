"""``python -m fleet``: the Python agent of a run, and the tools around it.

- ``agent --vehicle ID --prefix P --scenario S``: run vehicle ID's Python law as an agent of the
  run (the launcher starts it, as it starts ``fleet agent``);
- ``probe --scenario S [--vehicle ID]...``: load every Python law of a scenario as its agent
  would, and print what the launcher needs of them (JSON);
- ``stubs``: the type stubs (``fleet/__init__.pyi``); ``table``: the docs' field table;
- ``bench --scenario S --vehicle ID``: the cost of one ``step`` (the agent's round trip).
"""

import argparse
import signal
import sys

from . import _fleet  # type: ignore[attr-defined]  # the extension module, untyped


def main(argv=None):
    p = argparse.ArgumentParser(
        prog="python -m fleet",
        description="Run a vehicle's control law written in Python as an agent of a fleet run.",
        # Unwrapped: `--version` prints the wire line as one line.
        formatter_class=argparse.RawTextHelpFormatter,
    )
    p.add_argument("--version", action="version", version=_fleet.__version__)
    sub = p.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True

    a = sub.add_parser("agent", help="run a vehicle's Python law as an agent of the run")
    a.add_argument("--vehicle", required=True, help="which follower, 1…N")
    a.add_argument("--prefix", required=True, help="the run's iceoryx2 prefix")
    a.add_argument("--scenario", required=True, help="the resolved scenario (JSON)")

    pr = sub.add_parser("probe", help="load a scenario's Python laws and describe them (JSON)")
    pr.add_argument("--scenario", required=True, help="the resolved scenario (JSON)")
    pr.add_argument(
        "--vehicle",
        action="append",
        default=[],
        help="probe this follower's law (repeatable; default: every Python law)",
    )

    sub.add_parser("stubs", help="print the type stubs (fleet/__init__.pyi)")
    sub.add_parser("table", help="print the field table of docs/python-api.md")

    b = sub.add_parser("bench", help="time one step of a law (the agent's whole round trip)")
    b.add_argument("--scenario", required=True)
    b.add_argument("--vehicle", required=True)
    b.add_argument("-n", type=int, default=100_000)
    b.add_argument("--neighbours", type=int, default=2)

    args = p.parse_args(argv)
    if args.command == "agent":
        # The run's signal handling (Rust's, installed first thing by the agent) ends the run on
        # SIGINT and SIGTERM; Python's default SIGINT handler would instead raise a
        # KeyboardInterrupt in the middle of a step.
        signal.signal(signal.SIGINT, signal.SIG_DFL)
        return _fleet.agent(args.vehicle, args.prefix, args.scenario)
    if args.command == "probe":
        return _fleet.probe(args.scenario, args.vehicle)
    if args.command == "stubs":
        sys.stdout.write(_fleet.stubs())
        return 0
    if args.command == "table":
        sys.stdout.write(_fleet.table())
        return 0
    if args.command == "bench":
        s = _fleet.bench(args.scenario, args.vehicle, args.n, args.neighbours)
        print(f"{s * 1e6:.2f} µs per step ({args.n} steps, leader + {args.neighbours} neighbours)")
        return 0
    p.error(f"unknown command {args.command}")
    return 2


if __name__ == "__main__":
    sys.exit(main())
