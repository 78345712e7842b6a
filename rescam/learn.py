"""``rescam learn``: concept learning on a scene file and everything a run writes.

``--method`` picks a row of Table 9: TRUEWORDS learns from the transcripts; baseline, mi, clm and
rescam run Algorithm 1 (:mod:`rescam.inference.iterative`) from simulated or named lattices, and
the final concept learning (Fig. 4C) is what :func:`learn_arrays` scores.

A run directory holds ``metrics.json``, ``posterior.nc`` (ArviZ InferenceData, NetCDF),
``diagnostics.json`` (R-hat / ESS), ``config.toml`` (the config actually used) and
``distributions.png`` (like Fig. 8); Algorithm 1 runs add ``iterations.json`` (per iteration:
I^R of every list, the selected list, its lexicon, location words, concepts and the corpus the
LM was rebuilt from) and ``final_words.txt`` (the final recognition). Nothing is written unless
the whole run succeeded.
"""

from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import dataclass
from pathlib import Path

import arviz as az
import numpy as np

from rescam.config import RescamConfig, config_to_toml
from rescam.evaluation.figures import plot_distributions
from rescam.evaluation.metrics import TrueConcept, metrics_dict, true_concepts_from_truth, true_object_words
from rescam.inference.estimate import PointEstimate, point_estimate
from rescam.inference.fit import Fit, convergence, draws, fit, to_inference_data
from rescam.scenes.arrays import SceneArrays
from rescam.scenes.schema import SceneSet

METHODS = ("baseline", "mi", "clm", "rescam", "truewords", "rescam+o")   # Table 9 + Sec. 4, inference.iterative


@dataclass(frozen=True)
class LearnResult:
    arrays: SceneArrays
    fit: Fit
    estimate: PointEstimate
    metrics: dict
    diagnostics: dict
    idata: az.InferenceData
    true_concepts: list[TrueConcept] | None
    iterations: list | None = None            # Algorithm 1: rescam.inference.iterative.Iteration
    final_words: list[list[str]] | None = None


def true_concepts(scene_set: SceneSet, arrays: SceneArrays) -> list[TrueConcept] | None:
    """The generating concepts for PAR (section 5.2): the simulator's spec when the file records it,
    else estimated from the truth labels; None without truth."""
    spec = (scene_set.meta or {}).get("spec")
    if spec and spec.get("concepts"):
        return [
            TrueConcept(c["word"], math.radians(c["mean_angle_deg"]), c["kappa"],
                        spec.get("distance_mean"), spec.get("distance_sd"))
            for c in spec["concepts"]
        ]
    if np.all(arrays.true_concept < 0) or np.all(arrays.true_reference < 0):
        return None
    if any(w is None for w in arrays.true_location_word):
        return None
    return true_concepts_from_truth(arrays.angle, arrays.distance, arrays.cand_mask, arrays.true_concept,
                                    arrays.true_reference, arrays.true_location_word)


def learn_arrays(arrays: SceneArrays, cfg: RescamConfig, truth: list[TrueConcept] | None,
                 seed: int | None = None, method: str = "truewords", driver: str = "mcmc",
                 model: str = "rescam") -> LearnResult:
    """Fit, point-estimate (VI or Dahl partition, aligned labels), score and diagnose one word list
    (``driver``, ``model``: see :func:`rescam.inference.fit.fit`; ReSCAM+O adds the object words of
    eq. 25 and, with truth, their PAR: Table 12)."""
    result = fit(arrays, cfg, seed=seed, driver=driver, model=model)
    samples, _ = draws(result)
    estimate = point_estimate(samples, arrays.vocab, cfg.estimate.partition)
    has_truth = bool(np.any(arrays.true_concept >= 0))
    has_ref = bool(np.any(arrays.true_reference >= 0))
    metrics = metrics_dict(
        estimate,
        true_concept=arrays.true_concept if has_truth else None,
        true_reference=arrays.true_reference if has_ref else None,
        true_concepts=truth,
        seed=cfg.inference.seed,
        true_object_words=true_object_words(arrays.category, arrays.true_reference if has_ref else None,
                                            arrays.true_object_word),
    )
    idata = to_inference_data(result, vocab=arrays.vocab)
    diag = convergence(idata)
    metrics.update(
        method=method,
        mu=float(estimate.mu),
        sd_distance=float(1.0 / math.sqrt(estimate.lam)),
        mean_angles_deg=[float(np.degrees(a) % 360) for a in estimate.nu],
        kappa=[float(k) for k in estimate.kappa],
        concept_sizes=[int(round(w * arrays.n_scenes)) for w in estimate.weights],
        seconds=result.seconds,
        n_scenes=arrays.n_scenes,
        n_candidates=arrays.n_candidates,
    )
    return LearnResult(arrays, result, estimate, metrics, diag, idata, truth)


def learn(scene_set: SceneSet, cfg: RescamConfig, method: str = "truewords",
          seed: int | None = None, base_dir=None, progress: bool = False, objects: bool = False) -> LearnResult:
    """Learn with a method of Table 9 (``base_dir``: where the scenes' lattice files are);
    ``objects`` learns TRUEWORDS with the ReSCAM+O model (the transcripts' object words too)."""
    if method not in METHODS:
        raise ValueError(f"--method: unknown method {method!r} (choose from {', '.join(METHODS)})")
    if objects and method != "truewords":
        raise ValueError("--objects: only with --method truewords (rescam+o is Algorithm 1 with objects)")
    if method == "truewords":
        arrays = scene_set.to_arrays()
        return learn_arrays(arrays, cfg, true_concepts(scene_set, arrays), seed,
                            model="rescam+o" if objects else "rescam")
    from rescam.inference.iterative import run_algorithm1

    res = run_algorithm1(scene_set, cfg, method, seed=seed, base_dir=base_dir, progress=progress)
    final = res.final
    metrics = dict(final.metrics, iterations=[it.summary() for it in res.iterations],
                   mutual_information=[it.mutual_information for it in res.iterations],
                   concept_words=final.metrics["location_words"], phase_seconds=res.seconds,
                   seconds=float(sum(res.seconds.values())))
    return dataclasses.replace(final, metrics=metrics, iterations=res.iterations, final_words=res.final_words)


def write_run(result: LearnResult, out: Path, cfg: RescamConfig) -> dict[str, Path]:
    """Write every output of a finished run into ``out`` (created)."""
    out.mkdir(parents=True, exist_ok=True)
    paths = {k: out / v for k, v in dict(
        metrics="metrics.json", posterior="posterior.nc", diagnostics="diagnostics.json",
        config="config.toml", figure="distributions.png").items()}
    metrics = dict(result.metrics, figure=str(paths["figure"]), diagnostics=result.diagnostics)
    paths["metrics"].write_text(json.dumps(metrics, indent=2) + "\n")
    paths["diagnostics"].write_text(json.dumps(result.diagnostics, indent=2) + "\n")
    paths["config"].write_text(config_to_toml(cfg))
    result.idata.to_netcdf(str(paths["posterior"]), engine="h5netcdf")
    if result.iterations is not None:
        paths["iterations"] = out / "iterations.json"
        paths["iterations"].write_text(json.dumps([dataclasses.asdict(it) for it in result.iterations]) + "\n")
        paths["final_words"] = out / "final_words.txt"
        paths["final_words"].write_text("".join(" ".join(u) + "\n" for u in result.final_words))
    plot_distributions(result.true_concepts, result.estimate, paths["figure"])
    return paths
