"""What every command line of the project shares: plain-text help with its defaults shown."""

from __future__ import annotations

import argparse
import re
import sys
from pathlib import Path

_LITERAL = re.compile(r"``([^`]+)``|`([^`]+)`")


def plain_help(doc: str | None) -> str:
    """A module docstring as ``--help`` text: reStructuredText literals as plain text."""
    return _LITERAL.sub(lambda m: m.group(1) or m.group(2), doc or "").strip()


#: Exit codes every command shares (a command documents its own in its epilog).
EXIT_OK, EXIT_RUN_FAILED, EXIT_BAD_INPUT = 0, 1, 2


class HelpFormatter(argparse.RawDescriptionHelpFormatter):
    """Descriptions kept as written (paragraphs); each option's default shown when it has one."""

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        default = action.default
        unset = default is None or default is False or default == [] or default == argparse.SUPPRESS
        shown = not unset and "default" not in text
        if shown and action.option_strings:
            text += f" (default: {default})"
        return text


class CommandParser(argparse.ArgumentParser):
    """A command line: help from the module docstring, defaults shown, usage errors in one line.

    A usage error prints ``prog: error: message`` on stderr and exits with
    :data:`EXIT_BAD_INPUT`, without the usage dump.
    """

    def __init__(self, prog: str, doc: str | None, epilog: str | None = None) -> None:
        super().__init__(
            prog=prog, description=plain_help(doc), formatter_class=HelpFormatter, epilog=epilog
        )

    def error(self, message):  # noqa: D102
        print(f"{self.prog}: error: {message}", file=sys.stderr)
        raise SystemExit(EXIT_BAD_INPUT)


def run_folder_parser(prog: str, doc: str | None, optional: bool = False):
    """The command line of a tool that reads a run's output folder (its first argument)."""
    parser = CommandParser(
        prog, doc, "exit codes: 0 written; 2 bad input (no such run, no provenance, no library)"
    )
    parser.add_argument(
        "run_dir",
        type=Path,
        nargs="?" if optional else None,
        help="a run's output folder (python -m runtime.simulate)",
    )
    return parser


def no_run_in(folder: Path | None) -> bool:
    """True, after saying so on stderr, when ``folder`` holds no run (no result.npz)."""
    if folder is not None and (Path(folder) / "result.npz").is_file():
        return False
    print(f"error: {folder}: no result.npz in this folder", file=sys.stderr)
    return True
