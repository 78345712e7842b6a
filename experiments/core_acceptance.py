"""Acceptance runs of the core issue: TRUEWORDS on Experiment I (J=3) and on a six-concept made-up
language, over seeds that no test uses. Prints a Markdown table per data set.

    .venv/bin/python experiments/core_acceptance.py [--seeds 10] [--first-seed 1000] [--candidates 3]
"""

from __future__ import annotations

import argparse
import statistics

import numpy as np

from rescam.config import load_config
from rescam.learn import learn
from rescam.scenes import simulate, simulate_experiment1, six_concepts_spec


def angle_errors(metrics: dict, spec_concepts) -> list[float]:
    """|learned - true| mean angle (deg) of each true concept, matched by its location word."""
    learned = dict(zip(metrics["location_words"], metrics["mean_angles_deg"]))
    errs = []
    for c in spec_concepts:
        a = learned.get(c["word"])
        errs.append(float("nan") if a is None else abs((a - c["mean_angle_deg"] + 180) % 360 - 180))
    return errs


def run(name: str, make, seeds, cfg) -> None:
    print(f"\n### {name}\n")
    print("| seed | ARI | ref. acc. | PAR | PAR of the true model | concepts | max angle err [deg] | mu | seconds |")
    print("|---|---|---|---|---|---|---|---|---|")
    rows = []
    for seed in seeds:
        scenes = make(seed)
        res = learn(scenes, cfg, seed=seed)
        m = res.metrics
        err = max(angle_errors(m, scenes.meta["spec"]["concepts"]))
        rows.append((m["ari"], m["reference_accuracy"], m["par"] - m["par_oracle"], m["n_concepts"], err, m["mu"]))
        print(f"| {seed} | {m['ari']:.3f} | {m['reference_accuracy']:.3f} | {m['par']:.3f} | {m['par_oracle']:.3f} | "
              f"{m['n_concepts']} | {err:.1f} | {m['mu']:.3f} | {m['seconds']:.1f} |", flush=True)
    ari, ref, par_gap, k, err, mu = zip(*rows)
    true_k = len(scenes.meta["spec"]["concepts"])
    print(f"\nmean ARI {statistics.mean(ari):.3f}, mean reference accuracy {statistics.mean(ref):.3f}, "
          f"PAR minus the true model's PAR: min {min(par_gap):+.3f}, max {max(par_gap):+.3f}; {sum(x == true_k for x in k)}/{len(k)} "
          f"runs with {true_k} concepts, max angle error {np.nanmax(err):.1f} deg, "
          f"max |mu - 1.0| {max(abs(m - 1.0) for m in mu):.3f} m")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--first-seed", type=int, default=1000)
    ap.add_argument("--candidates", type=int, default=3)
    args = ap.parse_args()
    cfg = load_config()
    seeds = range(args.first_seed, args.first_seed + args.seeds)
    j = args.candidates
    run(f"Experiment I, J={j}", lambda s: simulate_experiment1(j, s), seeds, cfg)
    run(f"Six concepts 60 deg apart, made-up language, J={j}",
        lambda s: simulate(six_concepts_spec(), j, s), seeds, cfg)


if __name__ == "__main__":
    main()
