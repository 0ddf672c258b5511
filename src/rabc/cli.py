"""The ``rabc`` command line.

Each sub-command lives in its own module of :mod:`rabc.commands` with two functions,
``add_parser(subparsers)`` and ``run(args) -> int``; they are discovered here.
"""

from __future__ import annotations

import argparse
import importlib
import pkgutil
import re
import sys
import tempfile
import textwrap
import traceback
import warnings

from . import __version__, commands
from .commands._exit import EXIT_BAD_INPUT, EXIT_CHECK_FAILED, EXIT_INTERRUPTED
from .errors import RabcError

__all__ = ["main"]


class _Formatter(argparse.HelpFormatter):
    """argparse's help, with every line of a text wrapped on its own: the description is one
    line, the exit statuses one line each (continued under their text)."""

    def _fill_text(self, text: str, width: int, indent: str) -> str:
        return "\n".join(textwrap.fill(line, width, initial_indent=indent,
                                        subsequent_indent=indent + " " * (5 * line[:1].isdigit()))
                         for line in text.splitlines())


class _Parser(argparse.ArgumentParser):
    """argparse, with ``-1e-3`` read as a (negative) number rather than an option name, so that
    ``--sample-time -1e-3`` gets rabc's own message; every command's help ends with its exit
    statuses."""

    def __init__(self, *args, **kwargs) -> None:
        kwargs.setdefault("formatter_class", _Formatter)
        super().__init__(*args, **kwargs)
        self._negative_number_matcher = re.compile(r"^-(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?$")


def _modules():
    for info in sorted(pkgutil.iter_modules(commands.__path__), key=lambda m: m.name):
        if not info.name.startswith("_"):
            yield importlib.import_module(f"{commands.__name__}.{info.name}")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="rabc",
        description="Robust adaptive backstepping control with an unknown input dead-zone.",
    )
    parser.add_argument("--version", action="version", version=f"rabc {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for mod in _modules():
        p = mod.add_parser(sub)
        p.set_defaults(_run=mod.run)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point: errors in the user's terms, one line; exit statuses in
    :mod:`rabc.commands._exit`.

    rabc's own refusals (:class:`~rabc.errors.RabcError`) and the operating system's
    (``OSError``: a file that cannot be read or written) exit with status 2. Anything else is an
    internal error of rabc: one line saying so, the traceback written to a file whose path is
    printed, exit status 1.
    """
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "_run", None):
        parser.print_help()
        return EXIT_BAD_INPUT
    try:
        with warnings.catch_warnings():
            warnings.showwarning = _one_line(args.command)
            return int(args._run(args) or 0)
    except (RabcError, OSError) as exc:
        print(f"rabc {args.command}: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        print(f"rabc {args.command}: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except Exception as exc:  # a bug of rabc's: say so, keep the traceback for the report
        return _internal_error(args.command, exc)


def _one_line(command: str):
    """``warnings.showwarning`` for a command: a warning is one line in the user's terms,
    ``rabc CMD: warning: …``, without Python's file, line and source."""
    def show(message, category, filename, lineno, file=None, line=None) -> None:
        text = " ".join(str(message).split())
        print(f"rabc {command}: warning: {text}", file=file or sys.stderr)
    return show


def _internal_error(command: str, exc: Exception) -> int:
    text = "".join(traceback.format_exception(exc))
    where = "(the traceback could not be written)"
    try:
        with tempfile.NamedTemporaryFile("w", prefix="rabc-internal-error-", suffix=".txt",
                                         delete=False) as fh:
            fh.write(f"rabc {__version__} {command}: {' '.join(sys.argv)}\n{text}")
        where = f"the traceback is in {fh.name}"
    except OSError:
        pass
    first = (str(exc).strip().splitlines() or [""])[0][:300]
    print(f"rabc {command}: internal error: {type(exc).__name__}: {first} (a bug in rabc, "
          f"please report it; {where})", file=sys.stderr)
    return EXIT_CHECK_FAILED


if __name__ == "__main__":
    sys.exit(main())
