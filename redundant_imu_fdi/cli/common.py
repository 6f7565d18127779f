"""
What the subcommands share: the user-error type, its one-line form, the progress bar.

Its own module so that the subcommands never import cli/main.py (which imports them).
"""
from __future__ import annotations

import sys

PROG = 'redundant-imu-fdi'


class CliError(Exception):
    """A user error: printed as one line on stderr, exit code 2."""


def one_line(err: BaseException) -> str:
    """Return the error's text on one line (whitespace collapsed), else its type name."""
    return ' '.join(str(err).split()) or type(err).__name__


def progress_bar(total: int, desc: str, unit: str = 'it'):
    """Return a tqdm bar on stderr when it is a terminal, else a silent stand-in."""
    from tqdm import tqdm

    return tqdm(total=total, desc=desc, unit=unit, disable=not sys.stderr.isatty(), leave=False)
