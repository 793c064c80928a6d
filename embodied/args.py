"""Command-line parsing shared by the ``embodied`` subcommands.

Every subcommand refuses bad input the same way: one line naming the option and what it
allows, exit status 2, before any work starts.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import NoReturn

__all__ = ["Parser", "path_arg"]


class Parser(argparse.ArgumentParser):
    """An ``ArgumentParser`` whose errors are one line (``error: ... (see --help)``)
    instead of the usage block and then the error."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"error: {message} (see --help)\n")


def path_arg(text: str) -> Path:
    """An argparse ``type`` for a file or folder name: refuses an empty one, which
    ``Path("")`` would read as the current folder."""
    if not text.strip():
        raise argparse.ArgumentTypeError("an empty name: give a file or folder")
    return Path(text)
