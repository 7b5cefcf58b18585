"""The ``ccmpc`` command line.

Exit status 0 on success, 2 for bad input (one line on stderr naming the flag),
no traceback for user errors. The formation-flight commands of DESIGN 4
(``run``, ``compare``, ``scenarios``, ``check``, ``animate``, ``sweep``) come with
the formation controller; today the CLI offers the solver demo.
"""

from __future__ import annotations

import argparse
import sys

from ccmpc import __version__
from ccmpc.errors import CcmpcError


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``ccmpc`` console script."""
    argv = list(sys.argv[1:] if argv is None else argv)
    parser = argparse.ArgumentParser(prog="ccmpc", description=__doc__.splitlines()[0])
    parser.add_argument("--version", action="version", version=f"ccmpc {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    demo = sub.add_parser("demo", help="run a solver demo (cartpole)")
    demo.add_argument("name", choices=["cartpole"], help="which demo")
    args, rest = parser.parse_known_args(argv)
    if args.command is None:
        parser.print_help()
        return 2
    try:
        if args.command == "demo":
            from ccmpc.examples import cartpole_demo

            return cartpole_demo.main(rest, prog="ccmpc demo cartpole")
    except CcmpcError as exc:
        print(f"ccmpc: error: {exc}", file=sys.stderr)
        return 2
    return 2  # pragma: no cover - argparse restricts the commands


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
