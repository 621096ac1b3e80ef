"""One ``voodoo`` command in a child process, timed and measured by the kernel's accounting of
that one child (``os.wait4``): what the benchmarks that run whole commands share."""

from __future__ import annotations

import os
import resource
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path


def voodoo() -> list[str]:
    """The ``voodoo`` command of this interpreter's environment."""
    script = Path(sys.executable).with_name("voodoo")
    return [str(script)] if script.exists() else [sys.executable, "-m", "voodoo_cli"]


@dataclass(frozen=True)
class Run:
    """A finished command: its output (stdout and stderr), exit code, wall seconds, and the
    child's resource usage (``ru_maxrss`` KiB, ``ru_utime``/``ru_stime`` seconds)."""

    output: str
    exit_code: int
    wall_s: float
    usage: resource.struct_rusage


def run_voodoo(args: list[str]) -> Run:
    """Run ``voodoo ARGS...`` to its end."""
    start = time.perf_counter()
    process = subprocess.Popen([*voodoo(), *args], stdout=subprocess.PIPE,
                               stderr=subprocess.STDOUT, text=True)
    output = process.stdout.read()
    _, status, usage = os.wait4(process.pid, 0)
    return Run(output, os.waitstatus_to_exitcode(status), time.perf_counter() - start, usage)
