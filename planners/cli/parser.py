"""The argument parser of every ga-drive command: a usage error is one line, not the usage.

argparse prints the whole usage block (twenty lines for ``ga-drive-evaluate``) before the one
line that says what is wrong; :class:`CommandParser` prints only that line, the option first
and a pointer to ``--help``::

    ga-drive-evaluate: error: --seeds: invalid int value: 'x' (run with --help for usage)
"""

from __future__ import annotations

import argparse
import re
from typing import NoReturn

HELP_HINT = "(run with --help for usage)"
"""Ends every usage error."""
_ARGUMENT_PREFIX = re.compile(r"^argument (\S+): ")
"""argparse's ``argument --seeds: ...``: the option is kept, the word dropped."""


class CommandParser(argparse.ArgumentParser):
    """An :class:`argparse.ArgumentParser` whose errors are ``PROG: error: MESSAGE (hint)``.

    The description keeps its line breaks (the module docstring's examples) unless another
    ``formatter_class`` is given.
    """

    def __init__(self, *args, **kwargs) -> None:
        kwargs.setdefault("formatter_class", argparse.RawDescriptionHelpFormatter)
        super().__init__(*args, **kwargs)

    def error(self, message: str) -> NoReturn:
        """Exit 2 with one line on stderr: the program, the message and the hint."""
        text = _ARGUMENT_PREFIX.sub(r"\1: ", message)
        self.exit(2, f"{self.prog}: error: {text} {HELP_HINT}\n")
