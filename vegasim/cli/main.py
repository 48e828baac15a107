"""``vegasim`` entry point: dispatch to one module per subcommand.

User errors (:class:`vegasim.errors.UserError`) are printed as one line on stderr with exit
code 2 and no traceback, and so are OSErrors (a file that cannot be read or written, named
in the line); anything else is a bug and keeps its traceback.
"""

from __future__ import annotations

import argparse
import importlib
import logging
import sys

from ..errors import UserError

# name -> module under vegasim.cli; each module has HELP, add_arguments(parser), run(args).
COMMANDS = {
    "run": "run",
    "compare": "compare",
    "demo": "demo",
    "encode": "encode",
    "stream": "stream",
    "scene": "scene",
    "render": "render",
    "viz": "viz",
    "calibrate": "calibrate",
    "profiles": "profiles",
    "scenario": "scenario",
    "sweep": "sweep",
    "report": "report",
    "paper": "paper",
}


class _Parser(argparse.ArgumentParser):
    """An ArgumentParser whose usage errors exit with code 2 in one line (argparse's own
    convention), without printing the whole usage block twice."""

    def error(self, message: str) -> None:  # type: ignore[override]
        self.exit(2, f"{self.prog}: error: {message}\n")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="vegasim",
        description="Simulate Vega-style 3DGS volumetric video playback on a mobile SoC.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    parser.add_argument("-v", "--verbose", action="store_true", help="log progress details")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    for name, modname in COMMANDS.items():
        mod = importlib.import_module(f"vegasim.cli.{modname}")
        p = sub.add_parser(
            name,
            help=mod.HELP,
            description=mod.__doc__,
            formatter_class=argparse.ArgumentDefaultsHelpFormatter,
        )
        mod.add_arguments(p)
        p.set_defaults(_run=mod.run)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run the CLI in-process; returns the exit code (tests call this directly)."""
    parser = build_parser()
    args = parser.parse_args(argv)
    logging.basicConfig(
        level=logging.INFO if args.verbose else logging.WARNING,
        format="%(levelname)s %(name)s: %(message)s",
    )
    if not getattr(args, "_run", None):
        parser.print_help()
        return 2
    try:
        return int(args._run(args) or 0)
    except UserError as e:
        sys.stderr.write(f"vegasim {args.command}: error: {e}\n")
        return 2
    except OSError as e:
        # A file that cannot be read or written (a folder where a file belongs, a full or
        # read-only disk) is the environment, not a bug: one line naming the file (-v logs
        # the traceback).
        from ..outdir import oserror_line

        logging.getLogger("vegasim").info("OSError", exc_info=True)
        sys.stderr.write(f"vegasim {args.command}: error: {oserror_line(e)}\n")
        return 2
    except KeyboardInterrupt:
        sys.stderr.write("vegasim: interrupted\n")
        return 130


def entry() -> None:
    sys.exit(main())
