"""Where and how a study's results were made: its command line, the machine and the libraries.

:func:`provenance` is what a run record (``run.json``, ``config.json``) keeps of the machine:
the CPU and its x86-64 ISA level, the numba compile target, the versions of every package
whose code computes numbers of an episode, and the environment variables that change which
code paths those packages take (docs/reproducibility.md says why each one matters).
"""

from __future__ import annotations

import json
import os
import platform
import shlex
import sys
import time
from collections.abc import Iterable, Sequence
from importlib import metadata
from pathlib import Path

NUMERIC_PACKAGES = ("numpy", "numba", "llvmlite", "scipy", "torch", "stable-baselines3",
                    "gymnasium", "casadi")
"""Distributions whose code computes an episode's numbers (their versions are recorded)."""
PATH_VARIABLES = ("NUMBA_CPU_NAME", "NUMBA_CPU_FEATURES", "NPY_DISABLE_CPU_FEATURES",
                  "GLIBC_TUNABLES", "ATEN_CPU_CAPABILITY", "MKL_CBWR", "OPENBLAS_CORETYPE")
"""Environment variables that select other machine code in those packages (recorded if set)."""

ISA_LEVELS = (
    ("x86-64-v1", frozenset({"lm", "cmov", "cx8", "fpu", "fxsr", "mmx", "syscall", "sse",
                             "sse2"})),
    ("x86-64-v2", frozenset({"cx16", "lahf_lm", "popcnt", "pni", "sse4_1", "sse4_2",
                             "ssse3"})),
    ("x86-64-v3", frozenset({"avx", "avx2", "bmi1", "bmi2", "f16c", "fma", "abm", "movbe",
                             "xsave"})),
    ("x86-64-v4", frozenset({"avx512f", "avx512bw", "avx512cd", "avx512dq", "avx512vl"})),
)
"""The x86-64 psABI levels and the /proc/cpuinfo flags each adds to the one before
(``pni`` is SSE3, ``abm`` is LZCNT, ``xsave`` stands for OSXSAVE)."""


def isa_level(flags: str | Iterable[str]) -> str | None:
    """Highest x86-64 ISA level whose flags (cumulative) are all in ``flags``.

    ``flags``: the ``flags`` line of /proc/cpuinfo (space separated) or its words. None when
    not even x86-64-v1's are there (another architecture).
    """
    present = set(flags.split()) if isinstance(flags, str) else set(flags)
    level = None
    for name, needed in ISA_LEVELS:
        if not needed <= present:
            break
        level = name
    return level


def _cpuinfo() -> dict[str, str]:
    """First processor's fields of /proc/cpuinfo (empty where there is none)."""
    try:
        text = open("/proc/cpuinfo", encoding="utf-8", errors="replace").read()
    except OSError:
        return {}
    fields = {}
    for line in text.split("\n\n")[0].splitlines():
        key, _, value = line.partition(":")
        fields[key.strip()] = value.strip()
    return fields


def _version(distribution: str) -> str | None:
    try:
        return metadata.version(distribution)
    except metadata.PackageNotFoundError:
        return None


def numba_target() -> str:
    """The CPU that numba compiles kernels for (LLVM's name): ``NUMBA_CPU_NAME`` or the host."""
    import numba
    from llvmlite import binding

    return numba.config.CPU_NAME or binding.get_host_cpu_name()


def provenance() -> dict:
    """The machine and software of this process, for a run record (module docstring).

    Keys: ``cpu`` (model name), ``isa_level`` (:func:`isa_level`), ``cores``,
    ``numba_target`` (:func:`numba_target`), ``python``, ``glibc`` (None off glibc),
    ``packages`` (version of each of :data:`NUMERIC_PACKAGES`, None when not installed) and
    ``environment`` (those of :data:`PATH_VARIABLES` that are set).
    """
    cpu = _cpuinfo()
    libc, libc_version = platform.libc_ver()
    return {
        "cpu": cpu.get("model name") or platform.processor() or platform.machine(),
        "isa_level": isa_level(cpu.get("flags", "")),
        "cores": os.cpu_count(),
        "numba_target": numba_target(),
        "python": platform.python_version(),
        "glibc": libc_version if libc == "glibc" else None,
        "packages": {name: _version(name) for name in NUMERIC_PACKAGES},
        "environment": {name: os.environ[name] for name in PATH_VARIABLES if name in os.environ},
    }


def machine_line() -> str:
    """Machine, Python and date, for the header of a results document."""
    info = provenance()
    return (f"{info['cpu']} ({info['isa_level']}) with {info['cores']} cores, "
            f"Python {info['python']}, {time.strftime('%Y-%m-%d')}")


def command_line(module: str, argv: Sequence[str] | None) -> str:
    """``python -m module`` and its arguments (``argv``, or this process's when None)."""
    return f"python -m {module} {shlex.join(sys.argv[1:] if argv is None else argv)}".rstrip()


def produced_by(run: dict, machine: bool = True) -> str:
    """Markdown naming a run record's command (and machine), then each addition's.

    ``run`` holds ``command`` and ``machine`` (:func:`command_line`, :func:`machine_line`) and
    optionally ``additions``, each with its ``command``, ``machine`` and ``policies``.
    """
    def one(entry):
        return f"`{entry['command']}`" + (f" on {entry['machine']}" if machine else "")

    text = one(run)
    for added in run.get("additions", []):
        text += f", then {one(added)} (the rows of {', '.join(added['policies'])})"
    return text


def run_entry(module: str, argv: Sequence[str] | None) -> dict:
    """A run record's entry for this process: its command, machine and provenance."""
    return {"command": command_line(module, argv), "machine": machine_line(),
            "provenance": provenance()}


def record_run(path: Path, entry: dict, add: bool) -> dict:
    """Write the run record at ``path`` and return it.

    The record is ``entry`` alone, or (``add``) the record already there with ``entry``
    appended to its ``additions``.
    """
    if add:
        run = json.loads(path.read_text())
        run["additions"] = [*run.get("additions", []), entry]
    else:
        run = entry
    path.write_text(json.dumps(run, indent=2))
    return run


def record_options_error(rebuild: bool, add: bool, policies, path: Path) -> str | None:
    """What is wrong with a study's ``--rebuild``/``--add`` options (None: nothing).

    ``--add`` needs policies and no ``--rebuild``; either needs the record at ``path``.
    """
    if add and (rebuild or not policies):
        return "--add needs --policy, and no --rebuild"
    if (rebuild or add) and not path.exists():
        return f"--{'rebuild' if rebuild else 'add'} needs a previous run's {path}"
    return None
