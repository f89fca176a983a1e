"""Where and how a study's results were made: its command line and the machine, for headers."""

from __future__ import annotations

import os
import platform
import shlex
import sys
import time
from collections.abc import Sequence


def machine_line() -> str:
    """Machine, Python and date, for the header of a results document."""
    return (f"{platform.machine()} {platform.processor() or ''} with {os.cpu_count()} cores, "
            f"Python {platform.python_version()}, {time.strftime('%Y-%m-%d')}")


def command_line(module: str, argv: Sequence[str] | None) -> str:
    """``python -m module`` and its arguments (``argv``, or this process's when None)."""
    return f"python -m {module} " + shlex.join(sys.argv[1:] if argv is None else list(argv))
