"""The ``orni`` command.

Each sub-command lives in its own module ``orni/cli/<name>.py`` exposing

    HELP: str                                   # one-line description
    def add_arguments(parser: argparse.ArgumentParser) -> None
    def run(args: argparse.Namespace) -> int    # exit status

and is listed in ``SUBCOMMANDS`` below.  ``--json`` output goes to stdout;
progress and human chatter go to stderr.
"""
from __future__ import annotations

import argparse
import importlib
import sys

from orni_sim.ros.env import ensure_ros_env
from orni_sim.base.errors import OrniError

#: sub-command name -> module under orni.cli
SUBCOMMANDS = {
    "aero": "aero",
    "tail": "tail",
    "trim": "trim",
    "sim": "sim",
    "campaign": "campaign",
    "sweep": "sweep",
    "run": "run",
    "replay": "replay",
    "report": "report",
    "mcap": "mcap_cmd",
}


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors and exit status 2."""

    def error(self, message: str):  # noqa: D401
        self.exit(2, f"{self.prog}: error: {message}\n")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="orni", description="orni: Slow Hawk ornithopter SIL stack")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    for name, modname in SUBCOMMANDS.items():
        try:
            mod = importlib.import_module(f"orni.cli.{modname}")
        except ModuleNotFoundError as exc:
            if exc.name == f"orni.cli.{modname}":
                continue  # sub-command not implemented yet
            raise
        p = sub.add_parser(name, help=mod.HELP, description=mod.HELP)
        mod.add_arguments(p)
        p.set_defaults(_run=mod.run)
    return parser


def main(argv: "list[str] | None" = None) -> int:
    try:
        ensure_ros_env()     # the DDS configuration (orni_sim.ros.network): children inherit it
    except OrniError as err:
        print(f"orni: error: {err}", file=sys.stderr)
        return err.exit_code
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "command", None):
        parser.print_help(sys.stderr)
        return 2
    try:
        return int(args._run(args) or 0)
    except OrniError as err:
        print(f"orni {args.command}: error: {err}", file=sys.stderr)
        return err.exit_code
    except KeyboardInterrupt:
        print(f"orni {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
