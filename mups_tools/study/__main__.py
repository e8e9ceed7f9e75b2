"""``surge-bench-study SUB [args]`` (``python -m mups_tools.study``): the study's subcommands
(package doc); each is its module's ``main(argv)``, run in this process."""
from __future__ import annotations

import sys

from mups_tools.study import apex_budget, checkpoints, frontier, policies

COMMANDS = {"checkpoints": checkpoints, "policies": policies, "apex-budget": apex_budget, "frontier": frontier}


def main(argv: list[str] | None = None) -> int:
    """Run one subcommand; exit code 2 with one line for an unknown one."""
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or argv[0] in ("-h", "--help"):
        print("usage: surge-bench-study {" + ",".join(COMMANDS) + "} [args]  (SUB --help for each)\n")
        for name, mod in COMMANDS.items():
            print(f"  {name:12s} {mod.__doc__.strip().splitlines()[0]}")
        return 0 if argv else 2
    if argv[0] not in COMMANDS:
        print(f"surge-bench-study: unknown subcommand {argv[0]!r}; allowed: {', '.join(COMMANDS)}", file=sys.stderr)
        return 2
    return COMMANDS[argv[0]].main(argv[1:])


def cli() -> None:
    """The console script."""
    sys.exit(main())


if __name__ == "__main__":
    cli()
