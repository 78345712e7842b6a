"""What is in each concept of a trial's final fit: its scenes, their words and references.

About half of Experiment I's ReSCAM trials at J = 3 end with more concepts than the four true ones
(docs/algorithm1.md). This script reruns one grid cell (same seeds, so the same row as the grid's)
and prints, for every concept of the final point estimate (Fig. 4C's recognition, then concept
learning): its size, mean angle nu and kappa, its most probable words with phi, and per scene the
true concept's word, the true reference's angle, whether the estimated reference is the true one,
the final recognised words, and how often each of those words occurs in the whole final corpus
(a word seen once cannot tie a scene to a concept).

Run from the repository root (one trial: about 1-3 minutes on 2 cores)::

    .venv/bin/python experiments/final_concepts.py configs/experiment1.toml \\
        --method rescam --candidates 3 --trial 9 \\
        [--condition NAME] [--out experiments/results/final_concepts/experiment1_rescam_j3_t9.md]
"""

from __future__ import annotations

import argparse
import collections
import math
from pathlib import Path

import numpy as np

from rescam.grid import cell_inputs
from rescam.inference.iterative import run_algorithm1


def concept_rows(result, scenes) -> list[dict]:
    """Per concept of the final point estimate: size, nu (deg), kappa, top words, and its scenes."""
    est, arrays = result.final.estimate, result.final.arrays
    counts = collections.Counter(w for words in result.final_words for w in words)
    rows = []
    for s in range(len(est.weights)):
        members = np.flatnonzero(est.partition == s)
        top = np.argsort(-est.phi[s])[:4]
        scene_rows = []
        for n in members:
            scene = scenes.scenes[n]
            ref = scene.truth.reference
            scene_rows.append({
                "scene": int(n), "true_word": arrays.true_location_word[n],
                "true_angle_deg": math.degrees(scene.candidates[ref].angle) % 360.0,
                "reference_ok": bool(est.reference[n] == arrays.true_reference[n]),
                "words": [(w, counts[w]) for w in result.final_words[n]]})
        rows.append({"concept": s, "size": int(len(members)), "nu_deg": math.degrees(est.nu[s]) % 360.0,
                     "kappa": float(est.kappa[s]),
                     "top_words": [(est.vocab[t], float(est.phi[s][t])) for t in top], "scenes": scene_rows})
    return rows


def markdown(rows: list[dict], title: str) -> str:
    lines = [f"# Final concepts: {title}", ""]
    for r in rows:
        top = ", ".join(f"{w} {p:.3f}" for w, p in r["top_words"])
        lines += [f"## Concept {r['concept']}: {r['size']} scenes, nu {r['nu_deg']:.0f} deg, "
                  f"kappa {r['kappa']:.1f}", "", f"Most probable words (phi): {top}", "",
                  "| scene | true word | true reference angle [deg] | reference estimated right | "
                  "final words (count in the final corpus) |", "|---|---|---|---|---|"]
        for sc in r["scenes"]:
            words = " ".join(f"{w} ({c})" for w, c in sc["words"])
            lines.append(f"| {sc['scene']} | {sc['true_word']} | {sc['true_angle_deg']:.0f} | "
                         f"{'yes' if sc['reference_ok'] else 'no'} | {words} |")
        lines.append("")
    return "\n".join(lines)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("config", help="experiment TOML (e.g. configs/experiment1.toml)")
    ap.add_argument("--condition", default="")
    ap.add_argument("--method", default="rescam")
    ap.add_argument("--candidates", type=int, default=3)
    ap.add_argument("--trial", type=int, default=0)
    ap.add_argument("--out", type=Path, default=None)
    args = ap.parse_args(argv)
    cfg, _, scenes, dseed, seed = cell_inputs(args.config, args.condition, args.method, args.candidates, args.trial)
    if args.method == "truewords":
        ap.error("--method truewords has no recognised words to show; use an Algorithm 1 method")
    result = run_algorithm1(scenes, cfg, args.method, seed=seed, data_seed=dseed)
    title = (f"`{args.config}`{' ' + args.condition if args.condition else ''}, {args.method}, "
             f"J = {args.candidates}, trial {args.trial}")
    text = markdown(concept_rows(result, scenes), title)
    print(text)
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(text + "\n")


if __name__ == "__main__":
    main()
