"""The ``conceptact`` command. Each verb lives in its own module exposing ``register(subparsers)``."""

from __future__ import annotations

import argparse
import importlib
import sys

# Verb modules, in the order `conceptact --help` lists them. Each defines register(subparsers), which adds
# its parser and sets `func` (args -> exit code).
COMMANDS = [
    "conceptact.cli.params",
    "conceptact.cli.demo",
    "conceptact.cli.train",
    "conceptact.cli.annotate",
    "conceptact.cli.concepts",
    "conceptact.cli.tasks",
    "conceptact.cli.collect",
    "conceptact.cli.render",
    "conceptact.cli.eval",
    "conceptact.cli.sweep",
    "conceptact.cli.report",
]


class CLIError(Exception):
    """A user-facing error: printed as one line, exit code 2, no traceback."""


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="conceptact", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name in COMMANDS:
        importlib.import_module(name).register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args, extra = parser.parse_known_args(argv)
    if extra and not getattr(args, "accepts_overrides", False):
        parser.error(f"unrecognized arguments: {' '.join(extra)}")
    args.overrides = extra
    try:
        return int(args.func(args) or 0)
    except (CLIError, FileNotFoundError, FileExistsError, ValueError, KeyError) as err:
        msg = err.args[0] if isinstance(err, KeyError) and err.args else err
        print(f"conceptact {args.command}: error: {msg}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # re-import so CLIError is the class verb modules raise, not __main__'s copy
    from conceptact.cli.main import main as _main

    sys.exit(_main())
