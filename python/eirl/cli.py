"""The ``eirl`` command-line tool.

Each subcommand lives in its own module and registers itself through ``add_parser(subparsers)``;
errors raised by EIRL become a one-line message and a non-zero exit, never a traceback.
"""

from __future__ import annotations

import argparse
import sys
import warnings
from collections.abc import Callable, Sequence
from typing import NoReturn

from . import EirlError

Registrar = Callable[["argparse._SubParsersAction[argparse.ArgumentParser]"], None]


def _registrars() -> list[Registrar]:
    from . import benchmark, datasets, demo, record, stages, stream

    found: list[Registrar] = [
        demo.add_parser,
        record.add_parser,
        stream.add_parser,
        stages.add_parser,
        benchmark.add_parser,
        datasets.add_parser,
    ]
    # The decoder trainer needs the `train` extra (torch), imported only when it runs: its
    # options are always there, and without the extra it says which one to install.
    from .train import cli as train_cli

    found.append(train_cli.add_parser)
    return found


class _Parser(argparse.ArgumentParser):
    """An argument parser whose usage errors are one line (``eirl CMD: error: ...``), exit 2."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def build_parser() -> argparse.ArgumentParser:
    """The argument parser with every available subcommand."""
    parser = _Parser(
        prog="eirl",
        description="EEG-based inverse reinforcement learning for safe path planning.",
    )
    from . import __version__

    parser.add_argument("--version", action="version", version=f"eirl {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    for register in _registrars():
        register(sub)
    return parser


def _one_line(e: BaseException) -> str:
    """An error's message on one line (a message spanning lines is joined with "; ")."""
    text = str(e) or type(e).__name__
    return "; ".join(part.strip() for part in text.splitlines() if part.strip())


def main(argv: Sequence[str] | None = None) -> int:
    """Runs the tool; returns the exit status (0 on success)."""
    parser = build_parser()
    args = parser.parse_args(argv)
    args.argv = list(sys.argv[1:] if argv is None else argv)  # as typed, for a record of the run
    from . import outputs

    try:
        # numpy's RuntimeWarnings (overflow, invalid value) would add lines to a one-line
        # error: the commands check their numbers themselves.
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            outputs.preflight(args)  # the output policy, before any work (eirl.outputs)
            status = args.func(args)
    except (EirlError, OSError, ValueError, ImportError, MemoryError, OverflowError) as e:
        print(f"eirl {args.command}: error: {_one_line(e)}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"eirl {args.command}: interrupted", file=sys.stderr)
        return 130
    return int(status or 0)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
