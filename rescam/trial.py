"""One trial of an experiment grid: simulate scenes, run one method of Table 9, return one row.

A trial is named by (method, J, trial index) and seeded from (base seed, method, J, trial):

* ``data_seed`` = f(base seed, J, trial) draws the scenes and the recognizer's lattices, so every
  method of a cell sees the same data (a paired design: Tukey's test compares like with like);
* ``seed`` = f(base seed, method, J, trial) seeds the segmenter and the kernel.

Both are stable hashes (:class:`numpy.random.SeedSequence` of the name's CRC-32), so any cell can
be rerun alone and gives the same row.
"""

from __future__ import annotations

import time
import zlib
from typing import Any

import numpy as np

from rescam.config import RescamConfig, config_from_dict
from rescam.machine import machine_info
from rescam.scenes.simulate import EXPERIMENT1, SimulationSpec, simulate

__all__ = ["trial_seed", "data_seed", "trial_scenes", "run_trial", "ROW_KEYS"]

#: The columns of a trial row (``trials.jsonl`` / ``table.csv``); ``seconds`` and
#: ``phase_seconds`` are timings and ``machine`` the CPU and library versions that computed the row
#: (:func:`rescam.machine.machine_info`); every other value is a function of the seeds alone, on
#: one machine and install (docs/experiments.md, "Seeds").
ROW_KEYS = ("method", "n_candidates", "trial", "seed", "data_seed", "ari", "par", "reference_accuracy",
            "n_concepts", "location_words", "par_by_word", "mu", "sd_distance", "mean_angles_deg",
            "kappa", "concept_sizes", "true_concepts", "distance_mean", "distance_sd", "num_warmup", "num_samples",
            "distractor_max_distance", "mutual_information", "iteration_words", "object_words", "object_par", "object_par_by_word",
            "learned_object_words", "seconds", "phase_seconds", "machine")


def _stable(*parts) -> int:
    words = [zlib.crc32(p.encode()) if isinstance(p, str) else int(p) for p in parts]
    return int(np.random.SeedSequence(words).generate_state(1, dtype=np.uint32)[0] >> 1)


def data_seed(base_seed: int, n_candidates: int, trial: int) -> int:
    """Seed of the scenes and lattices of cell (J, trial), shared by every method."""
    return _stable("data", base_seed, n_candidates, trial)


def trial_seed(base_seed: int, method: str, n_candidates: int, trial: int) -> int:
    """Seed of the segmenter and kernel of (method, J, trial)."""
    return _stable("trial", base_seed, method, n_candidates, trial)


def trial_scenes(method: str, n_candidates: int, trial: int, base_seed: int,
                 language: dict | SimulationSpec | None = None, per_concept: int | None = None):
    """(language spec, simulated scenes, data seed, trial seed) of one cell: what
    :func:`run_trial` gives Algorithm 1 (``rescam.grid.cell_inputs`` reads it from an experiment
    config, for scripts that rerun a cell their own way)."""
    spec = EXPERIMENT1 if language is None else (
        language if isinstance(language, SimulationSpec) else SimulationSpec.model_validate(language))
    dseed, seed = data_seed(base_seed, n_candidates, trial), trial_seed(base_seed, method, n_candidates, trial)
    return spec, simulate(spec, n_candidates, dseed, per_concept), dseed, seed


def run_trial(method: str, n_candidates: int, trial: int, base_seed: int, config: dict | RescamConfig,
              language: dict | SimulationSpec | None = None, per_concept: int | None = None) -> dict[str, Any]:
    """Run one trial and return its row (keys :data:`ROW_KEYS`; JSON-able).

    ``config`` is a :class:`RescamConfig` or its dict; ``language`` a :class:`SimulationSpec`
    (default: Experiment I, Tables 4-6) or its dict.  Plain arguments, so a trial pickles cheaply
    to a worker process or a Dask worker.
    """
    from rescam.inference.iterative import run_algorithm1

    cfg = config if isinstance(config, RescamConfig) else config_from_dict(config or {}, "experiment config")
    start = time.perf_counter()
    spec, scenes, dseed, seed = trial_scenes(method, n_candidates, trial, base_seed, language, per_concept)
    result = run_algorithm1(scenes, cfg, method, seed=seed, data_seed=dseed)
    m = result.final.metrics
    return {
        "method": method, "n_candidates": int(n_candidates), "trial": int(trial), "seed": seed,
        "data_seed": dseed, "ari": m.get("ari"), "par": m.get("par"),
        "reference_accuracy": m.get("reference_accuracy"), "n_concepts": m["n_concepts"],
        "location_words": m["location_words"], "par_by_word": m.get("par_by_word"),
        "mu": m["mu"], "sd_distance": m["sd_distance"], "mean_angles_deg": m["mean_angles_deg"],
        "kappa": m["kappa"], "concept_sizes": m["concept_sizes"],
        "true_concepts": [c.model_dump(mode="json") for c in spec.concepts],
        "distance_mean": spec.distance_mean, "distance_sd": spec.distance_sd,
        "num_warmup": cfg.inference.num_warmup, "num_samples": cfg.inference.num_samples,
        "distractor_max_distance": cfg.model.distractor_max_distance,  # e of eq. (2)
        "mutual_information": [max(it.mutual_information) for it in result.iterations],
        "iteration_words": [it.concept_words for it in result.iterations],
        # ReSCAM+O (Table 12): eq. (25)'s word per recognised category, and its PAR; None otherwise
        "object_words": m.get("object_words"), "object_par": m.get("object_par"),
        "object_par_by_word": m.get("object_par_by_word"), "learned_object_words": m.get("learned_object_words"),
        "seconds": time.perf_counter() - start, "phase_seconds": result.seconds,
        "machine": machine_info(),
    }
