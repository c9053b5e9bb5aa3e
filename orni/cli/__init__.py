"""The ``orni`` command.

Each sub-command lives in its own module ``orni/cli/<name>.py`` exposing

    def add_arguments(parser: argparse.ArgumentParser) -> None
    def run(args: argparse.Namespace) -> int    # exit status

and is listed with its one-line help in ``SUBCOMMANDS`` below.  Only the module of the command
being run is imported (a plug-in table: ``orni --help`` loads none of them, ``orni sim`` loads the
flight model but not Dask or the recorder).  ``--json`` output goes to stdout; progress and human
chatter go to stderr.
"""
from __future__ import annotations

import argparse
import importlib
import sys

from orni_sim.base.errors import OrniError
from orni_sim.ros.env import ensure_ros_env

#: sub-command name -> (module under orni.cli, one-line help)
SUBCOMMANDS = {
    "aero": ("aero", 'wing aerodynamics over one flapping cycle: mean/min/max lift, thrust, pitching moment'),
    "tail": ("tail", 'tail forces and moments (body FRD, lbf and lbf ft about the cg) at a tail angle of attack'),
    "trim": ("trim", 'trim: tail angle and state of the periodic (limit-cycle) trim in the aircraft config\'s trim '
                     'mode (orni trim --help names it)'),
    "sim": ("sim", 'run a scenario closed loop without ROS (plant + MRAC + pilot); write a result file'),
    "campaign": ("campaign", "run the thesis's experiment matrix in parallel processes and write a Markdown "
                             "report with figures"),
    "sweep": ("sweep", "run a parameter sweep (grid, list, uniform, normal, Latin hypercube) of a scenario on "
                       "local processes or Dask; write the result table (Parquet), the maps and report.md"),
    "run": ("run", 'run the ROS 2 SIL graph (plant, mrac, pilot, recorder, viewer) on a scenario and print its metrics'),
    "replay": ("replay", 'republish a recording onto ROS topics with /clock, or convert it to a rerun .rrd'),
    "report": ("report", 'thesis-style PNG figures and metrics from an MCAP recording'),
    "mcap": ("mcap_cmd", 'inspect (info) or repair (recover) an MCAP recording'),
}


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors and exit status 2."""

    def error(self, message: str):  # noqa: D401
        self.exit(2, f"{self.prog}: error: {message}\n")


def command_line(parser: argparse.ArgumentParser, args: argparse.Namespace, **override) -> str:
    """The command line (shell-quoted) that ``parser`` parses into ``args`` with ``override``
    applied (``dest=value``), every option at its default left out: a hint such as "run this to
    resume" is built from what was parsed, so it cannot drop an option the parser knows."""
    import shlex

    vals = {**vars(args), **override}
    words = parser.prog.split()
    for a in parser._actions:
        if isinstance(a, argparse._HelpAction) or a.dest.startswith("_"):
            continue
        v = vals.get(a.dest, a.default)
        if not a.option_strings:
            words += [str(x) for x in (v if isinstance(v, list) else [v])]
            continue
        if v is None or v == a.default:
            continue
        flag = max(a.option_strings, key=len)
        if a.nargs == 0:                      # store_true / store_false / store_const
            words.append(flag)
        elif isinstance(a, argparse._AppendAction):
            for x in v:
                words += [flag, str(x)]
        elif isinstance(v, list):
            words += [flag, *map(str, v)]
        else:
            words += [flag, str(v)]
    return " ".join(shlex.quote(w) for w in words)


def build_parser(command: "str | None" = None) -> argparse.ArgumentParser:
    """The ``orni`` parser; only ``command``'s module is imported and given its arguments."""
    parser = _Parser(prog="orni", description="orni: Slow Hawk ornithopter SIL stack")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    for name, (modname, help_text) in SUBCOMMANDS.items():
        p = sub.add_parser(name, help=help_text, description=help_text)
        if name == command:
            mod = importlib.import_module(f"orni.cli.{modname}")
            mod.add_arguments(p)
            p.set_defaults(_run=mod.run, _parser=p)
    return parser


def _command(argv: "list[str]") -> "str | None":
    """The sub-command named on the command line (the first argument that is not an option)."""
    return next((a for a in argv if not a.startswith("-")), None)


def main(argv: "list[str] | None" = None) -> int:
    try:
        ensure_ros_env()     # the DDS configuration (orni_sim.ros.network): children inherit it
    except OrniError as err:
        print(f"orni: error: {err}", file=sys.stderr)
        return err.exit_code
    argv = sys.argv[1:] if argv is None else list(argv)
    parser = build_parser(_command(argv))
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
