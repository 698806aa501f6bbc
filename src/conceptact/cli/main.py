"""The ``conceptact`` command. Each verb lives in its own module exposing ``register(subparsers)``."""

from __future__ import annotations

import argparse
import contextlib
import importlib
import os
import signal
import sys
import threading

# Verb modules, in the order `conceptact --help` lists them: the workflow (record, annotate, train, evaluate,
# study, report), then the tools around it. Each defines register(subparsers), which adds its parser and sets
# `func` (args -> exit code).
COMMANDS = [
    "conceptact.cli.collect",
    "conceptact.cli.annotate",
    "conceptact.cli.train",
    "conceptact.cli.eval",
    "conceptact.cli.sweep",
    "conceptact.cli.report",
    "conceptact.cli.demo",
    "conceptact.cli.tasks",
    "conceptact.cli.render",
    "conceptact.cli.params",
    "conceptact.cli.concepts",
]

DESCRIPTION = """\
Imitation learning with episode-level concepts: tag each demonstration with a few concepts (colour, shape,
location, target, order), train an ACT policy that learns from them (ConceptACT), deploy it on camera and
joint input alone. Data is LeRobot v3.0; the benchmark is a simulated SO-100 arm sorting and ordering.

workflow: collect (or record with LeRobot) → annotate → train → eval → sweep → report"""

EPILOG = """\
first run: `conceptact demo` collects demonstrations, trains ACT and ConceptACT and compares them (≈ 25 min
on 2 cores). `conceptact COMMAND --help` for each command."""


class CLIError(Exception):
    """A user-facing error: printed as one line, exit code 2, no traceback."""


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="conceptact",
        description=DESCRIPTION,
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {_version()}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name in COMMANDS:
        importlib.import_module(name).register(sub)
    _dress(sub)
    return parser


class HelpFormatter(argparse.RawDescriptionHelpFormatter):
    """Descriptions as written; each option's default appended unless it is unset or its help names it."""

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        default = action.default
        if (
            action.option_strings
            and not any(default is unset for unset in (None, False, argparse.SUPPRESS))  # 0 is a default
            and default not in ("", [], ())
            and not isinstance(action, (argparse._StoreTrueAction, argparse._HelpAction, argparse._VersionAction))
            and "default" not in text.lower()
        ):
            shown = " ".join(map(str, default)) if isinstance(default, (list, tuple)) else "%(default)s"
            text = f"{text} (default: {shown})" if text else f"default: {shown}"
        return text


def _dress(sub) -> None:
    """Every verb's page alike: a description (its one-line help when it has none, reST quotes dropped), the
    defaults shown, required options marked.
    """
    helps = {a.dest: a.help for a in sub._choices_actions}
    for verb, parser in sub.choices.items():
        parser.formatter_class = HelpFormatter
        parser.description = (parser.description or helps.get(verb) or "").replace("``", "`")
        for action in parser._actions:
            if action.required and action.option_strings and "required" not in (action.help or ""):
                action.help = f"{action.help} (required)" if action.help else "required"
        if parser._subparsers is not None:
            for group in parser._subparsers._group_actions:
                if isinstance(group, argparse._SubParsersAction):
                    _dress(group)


def _version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("conceptact")
    except PackageNotFoundError:  # run from a source tree that was never installed
        return "unknown (not installed)"


class Terminated(SystemExit):
    """SIGTERM (`kill`, a session or job scheduler ending): raised in the main thread so that `finally`
    blocks run: worker processes are stopped and half-written files cleaned up as on Ctrl-C.
    """


def _stop(signum, frame) -> None:
    raise Terminated(128 + signum)


@contextlib.contextmanager
def saying_where_stopped(message):
    """Ctrl-C or SIGTERM inside: print ``message()`` (where the work stands, how to go on) to stderr, then exit
    with 128 + the signal (130, 143), without a traceback.
    """
    try:
        yield
    except KeyboardInterrupt:
        print(message(), file=sys.stderr)
        raise SystemExit(128 + signal.SIGINT) from None
    except Terminated:
        print(message(), file=sys.stderr)
        raise


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args, extra = parser.parse_known_args(argv)
    if extra and not getattr(args, "accepts_overrides", False):
        parser.error(f"unrecognized arguments: {' '.join(extra)}")
    args.overrides = extra
    main_thread = threading.current_thread() is threading.main_thread()
    before = signal.signal(signal.SIGTERM, _stop) if main_thread else None
    try:
        code = int(args.func(args) or 0)
        sys.stdout.flush()  # a reader that has gone (`| head`) is met here, not in the interpreter's exit
        return code
    except BrokenPipeError:
        _detach_stdout()
        return 128 + signal.SIGPIPE
    except (CLIError, FileNotFoundError, FileExistsError, ValueError, KeyError) as err:
        msg = err.args[0] if isinstance(err, KeyError) and err.args else err
        print(f"conceptact {args.command}: error: {msg}", file=sys.stderr)
        return 2
    finally:
        if main_thread:
            signal.signal(signal.SIGTERM, signal.SIG_DFL if before is None else before)


def _detach_stdout() -> None:
    """Point stdout at /dev/null: its reader has gone, and what is still buffered would fail again at exit."""
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, sys.stdout.fileno())
    os.close(devnull)


if __name__ == "__main__":  # re-import so CLIError is the class verb modules raise, not __main__'s copy
    from conceptact.cli.main import main as _main

    sys.exit(_main())
