"""Which machine and install computed a result: recorded in every trial row (``machine``).

The same seeds give the same row on the same machine and install (docs/experiments.md). Across
machines, float32 results can differ in the last digits, and now and then such a difference sends
an MCMC chain down another path. XLA compiles for the CPU it runs on, so the vector extensions of
the CPU (AVX-512 or only AVX2) are part of what a row depends on; so are the versions of the
libraries that compute it. A row that records them lets a reader tell a changed result from a
changed machine. It also records the commit of the source tree it ran (``source``), when the
package runs from a git checkout (an editable install, as the README sets up).
"""

from __future__ import annotations

import copy
import functools
import os
import platform
import subprocess
from importlib import metadata
from pathlib import Path

__all__ = ["machine_info", "machine_label", "source_commit"]

#: CPU flags that change what XLA and LLVM (Numba) may emit, widest first.
VECTOR_FLAGS = ("avx512f", "avx2", "fma", "avx", "sse4_2", "neon", "asimd")
#: Libraries whose versions a row's values depend on.
PACKAGES = ("jax", "jaxlib", "numpyro", "numpy", "numba", "scipy")


def _cpuinfo(text: str) -> tuple[str, set[str]]:
    """(model name, flags) from the text of /proc/cpuinfo (first processor; '' / empty if absent)."""
    model, flags = "", set()
    for line in text.splitlines():
        key, _, value = line.partition(":")
        key = key.strip().lower()
        if key in ("model name", "hardware", "cpu model") and not model:
            model = value.strip()
        elif key in ("flags", "features") and not flags:
            flags = set(value.split())
    return model, flags


def _version(name: str) -> str | None:
    try:
        return metadata.version(name)
    except metadata.PackageNotFoundError:
        return None


def source_commit(path: str | Path = Path(__file__).parent) -> str | None:
    """The git commit of the checkout holding ``path``: 12 hex digits, '+modified' when a tracked
    Python file differs from it (results and configs written beside the code do not count).
    None outside a git checkout, without git, or where ``path`` holds no tracked file (a
    non-editable install into a virtual environment inside a checkout)."""
    def git(*args: str) -> str:
        return subprocess.run(["git", "-C", str(path), *args], capture_output=True, text=True,
                              check=True, timeout=10).stdout.strip()
    try:
        if not git("ls-files", "--", "."):
            return None
        commit = git("rev-parse", "--short=12", "HEAD")
        # ':(top)': every .py of the checkout, not only those under ``path`` (git's default)
        modified = bool(git("status", "--porcelain", "--untracked-files=no", "--", ":(top)*.py"))
    except (OSError, subprocess.SubprocessError):
        return None
    return commit + ("+modified" if modified else "")


def machine_info(cpuinfo: str | Path = "/proc/cpuinfo") -> dict:
    """The CPU (model, vector extensions, cores), the versions of Python and of :data:`PACKAGES`
    and the source commit (:func:`source_commit`), as a JSON-able dict (a fresh copy; computed
    once per process). Off Linux the model is ``platform.processor()`` and the extensions are
    unknown (empty)."""
    return copy.deepcopy(_machine_info(str(cpuinfo)))


@functools.lru_cache(maxsize=4)
def _machine_info(cpuinfo: str) -> dict:
    try:
        model, flags = _cpuinfo(Path(cpuinfo).read_text())
    except OSError:
        model, flags = "", set()
    return {
        "cpu": model or platform.processor() or platform.machine(),
        "vector": [f for f in VECTOR_FLAGS if f in flags],
        "cores": os.cpu_count(),
        "python": platform.python_version(),
        **{name: _version(name) for name in PACKAGES},
        "source": source_commit(),
    }


def machine_label(info: dict | None) -> str:
    """One line for a report, e.g. 'AMD EPYC (avx2 fma avx sse4_2), 2 cores; jax 0.10.2, numba 0.68.1;
    source 8e1f4a0086f8'."""
    if not isinstance(info, dict):
        return "not recorded"
    vector = " ".join(info.get("vector") or []) or "extensions unknown"
    libs = ", ".join(f"{k} {info[k]}" for k in ("jax", "numba") if info.get(k))
    source = info.get("source")
    return (f"{info.get('cpu') or 'unknown CPU'} ({vector}), {info.get('cores')} cores" + (f"; {libs}" if libs else "")
            + (f"; source {source}" if source else ""))
