"""Cheap stand-ins for rescam.trial.run_trial (tests/test_grid.py): top-level, so worker processes
unpickle them by name; free of JAX, so spawned workers start fast.

A row is a function of the cell alone, except the timings ``seconds`` and ``phase_seconds``.
``GRID_TEST_FAIL=method:J:trial`` makes that cell raise."""

from __future__ import annotations

import os
import time
import zlib

import numpy as np


def fake_trial(method, n_candidates, trial, base_seed, config, language=None, per_concept=None):
    start = time.perf_counter()
    if os.environ.get("GRID_TEST_FAIL") == f"{method}:{n_candidates}:{trial}":
        raise RuntimeError("injected failure")
    seed = zlib.crc32(f"{base_seed}/{method}/{n_candidates}/{trial}".encode())
    rng = np.random.default_rng(seed)
    return {"method": method, "n_candidates": n_candidates, "trial": trial, "seed": seed,
            "ari": float(rng.uniform(-1, 1)), "par": float(rng.uniform()),
            "reference_accuracy": float(rng.uniform()), "concept_sizes": rng.integers(0, 20, 4).tolist(),
            "par_by_word": {"mae": float(rng.uniform())}, "iterations": config["iterative"]["iterations"],
            "per_concept": per_concept, "distance_mean": (language or {}).get("distance_mean"),
            "seconds": time.perf_counter() - start,
            "phase_seconds": {"concept_learning": time.time() % 1}}


def slow_trial(method, n_candidates, trial, base_seed, config, language=None, per_concept=None):
    """fake_trial after a sleep: 0.3 s in trial 0, $GRID_TEST_SLEEP s (default 0.3) in the others."""
    time.sleep(0.3 if trial == 0 else float(os.environ.get("GRID_TEST_SLEEP", "0.3")))
    return fake_trial(method, n_candidates, trial, base_seed, config, language, per_concept)


def crash_trial(method, n_candidates, trial, base_seed, config, language=None, per_concept=None):
    """fake_trial, except that the cell $GRID_TEST_CRASH (method:J:trial) kills its worker process."""
    if os.environ.get("GRID_TEST_CRASH") == f"{method}:{n_candidates}:{trial}":
        os._exit(3)
    time.sleep(0.2)
    return fake_trial(method, n_candidates, trial, base_seed, config, language, per_concept)
