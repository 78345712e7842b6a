"""How often the first iteration's lists hold each true word whole, against how often the
recognizer's 1-best spells it right (step (i) of Algorithm 1, before any language model).

For each data seed: simulate the scenes (Experiment I or II, J = 3), draw the phoneme lattices
as Algorithm 1's first iteration does (data seed = segmenter seed = the seed), segment them
with the default segmenter settings plus any ``--set`` overrides, and count per true word w

- ``1-best``: share of the scenes saying w whose lattice 1-best phoneme string contains w's
  phonemes (the spelling is there to be found, possibly inside a longer token);
- ``whole``: share of those scenes whose segmentation holds w as one token, mean over the K lists;

and ``glue``: share of scenes with a token that starts with 'no' or 'yori' and contains a
location word (Experiment II's function word stuck to it). The made-up languages are not here.

    .venv/bin/python experiments/whole_words.py --experiment 2 --seeds 900 901
    .venv/bin/python experiments/whole_words.py --experiment 2 --seeds 900 901 --set length_mean=2.0

Prints one Markdown table row per run (append with ``--out FILE``).
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from rescam.config import load_config, setting
from rescam.lexicon.phonemes import romaji_to_phonemes
from rescam.lexicon.pipeline import phoneme_lattices, segment_scenes
from rescam.lexicon.recognizer import one_best
from rescam.scenes.simulate import TABLE11_OBJECT_WORDS, simulate_experiment1, simulate_experiment2

LOCATION = ("mae", "ushiro", "migi", "hidari")
FUNCTION = ("no", "yori")


def one_best_rates(scenes, lattices, words) -> dict[str, tuple[int, int]]:
    """Per word: (scenes whose 1-best contains its phonemes, scenes saying it)."""
    out = {w: [0, 0] for w in words}
    for sc, lat in zip(scenes.scenes, lattices):
        best = " ".join(one_best(lat))
        for w in set(sc.utterance.transcript.split()) & set(words):
            out[w][1] += 1
            out[w][0] += " ".join(romaji_to_phonemes(w)) in best
    return {w: tuple(v) for w, v in out.items()}


def whole_rates(lists, truth, words) -> dict[str, float]:
    """Per word: share of the scenes saying it whose segmentation has it as a token, mean over lists."""
    out = {}
    for w in words:
        idx = [n for n, t in enumerate(truth) if w in t]
        out[w] = float(np.mean([np.mean([w in lst[n] for n in idx]) for lst in lists.words]))
    return out


def glue_rate(lists, n_scenes) -> float:
    def glued(tok):
        return tok.startswith(FUNCTION) and any(loc in tok and tok != loc for loc in LOCATION)
    return float(np.mean([np.mean([any(glued(t) for t in lst[n]) for n in range(n_scenes)]) for lst in lists.words]))


def run(experiment: int, seeds, overrides: dict) -> dict:
    simulate = simulate_experiment2 if experiment == 2 else simulate_experiment1
    words = LOCATION + (TABLE11_OBJECT_WORDS if experiment == 2 else ())
    cfg = load_config(None, {f"segmentation.{k}": v for k, v in overrides.items()})
    best, whole, glue = {w: [0, 0] for w in words}, [], []
    for seed in seeds:
        scenes = simulate(3, seed)
        truth = [sc.utterance.transcript.split() for sc in scenes.scenes]
        for w, (hit, n) in one_best_rates(scenes, phoneme_lattices(scenes, cfg, seed=seed), words).items():
            best[w][0] += hit
            best[w][1] += n
        lists, _ = segment_scenes(scenes, cfg, seed=seed)
        whole.append(whole_rates(lists, truth, words))
        glue.append(glue_rate(lists, len(truth)))
    return {"words": words, "one_best": {w: h / max(n, 1) for w, (h, n) in best.items()},
            "whole": {w: float(np.mean([r[w] for r in whole])) for w in words}, "glue": float(np.mean(glue))}


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--experiment", type=int, choices=(1, 2), default=2)
    ap.add_argument("--seeds", type=int, nargs="+", default=[900, 901])
    ap.add_argument("--set", action="append", type=setting, default=[], metavar="KEY=VALUE",
                    help="a segmentation setting (config section [segmentation]), e.g. length_mean=2.0")
    ap.add_argument("--out", type=Path, default=None)
    args = ap.parse_args(argv)
    overrides = dict(args.set)
    start = time.perf_counter()
    res = run(args.experiment, args.seeds, overrides)
    label = ", ".join(f"{k} = {v}" for k, v in overrides.items()) or "defaults"
    cells = " | ".join(f"{res['one_best'][w]:.2f} / {res['whole'][w]:.2f}" for w in res["words"])
    head = (f"| settings | {' | '.join(res['words'])} | glue | seconds |\n"
            f"|---|{'---|' * len(res['words'])}---|---|\n")
    row = f"| {label} | {cells} | {res['glue']:.3f} | {time.perf_counter() - start:.0f} |\n"
    print(head + row, end="")
    if args.out:
        with args.out.open("a") as f:
            f.write(row)


if __name__ == "__main__":
    main()
