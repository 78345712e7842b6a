"""JAX set-up shared by the command line, the tests and the benchmarks.

Compilation dominates short runs (5-45 s per model on 2 cores), so every entry point turns on JAX's
persistent compilation cache: the second ``rescam learn`` on data of the same shape reuses the
compiled sweep. The cache lives in ``$RESCAM_JAX_CACHE`` (default ``~/.cache/rescam/jax``).
"""

from __future__ import annotations

import os
from pathlib import Path

import jax

_done = False


def cache_dir() -> Path:
    return Path(os.environ.get("RESCAM_JAX_CACHE", Path.home() / ".cache" / "rescam" / "jax"))


def configure_jax() -> Path:
    """Enable the persistent compilation cache (idempotent). Returns the cache folder."""
    global _done
    path = cache_dir()
    if not _done:
        path.mkdir(parents=True, exist_ok=True)
        jax.config.update("jax_compilation_cache_dir", str(path))
        jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.2)
        jax.config.update("jax_persistent_cache_min_entry_size_bytes", 0)
        _done = True
    return path
