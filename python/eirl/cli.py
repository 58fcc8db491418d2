"""The ``eirl`` command-line tool.

Each subcommand lives in its own module and registers itself through ``add_parser(subparsers)``;
errors raised by EIRL become a one-line message and a non-zero exit, never a traceback.
"""

from __future__ import annotations

import argparse
import importlib.util
import sys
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
    # The decoder trainer needs the `train` extra (torch), imported only when it runs.
    if importlib.util.find_spec("torch") is not None:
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


def main(argv: Sequence[str] | None = None) -> int:
    """Runs the tool; returns the exit status (0 on success)."""
    parser = build_parser()
    args = parser.parse_args(argv)
    args.argv = list(sys.argv[1:] if argv is None else argv)  # as typed, for a record of the run
    try:
        status = args.func(args)
    except EirlError as e:
        print(f"eirl {args.command}: error: {e}", file=sys.stderr)
        return 2
    except (OSError, ValueError, ImportError, MemoryError, OverflowError) as e:
        print(f"eirl {args.command}: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"eirl {args.command}: interrupted", file=sys.stderr)
        return 130
    return int(status or 0)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
