"""Does the segment beam prune the true words before the segmenter sees them?

The segmenter samples from the segments of each utterance's syllable lattice
(``lexicon/segments.py``): from every start node, at every depth, only the ``max_paths`` best
partial paths survive. For each data seed this script simulates the scenes (Experiment I or II,
J = 3), draws the first iteration's lattices exactly as Algorithm 1 does (uniform syllable LM;
the same streams as ``experiments/whole_words.py``), builds the segments at each ``max_paths``
asked for, and counts per true word w

- ``1-best``: scenes saying w whose lattice 1-best phoneme string contains w's phonemes;
- ``segment``: of those, the share whose segments spell w somewhere (w can be sampled at all);
- ``segment (all)``: the same share over every scene saying w;

and the mean number of segments per utterance (what the forward pass pays for). No sampling
happens here, so the counts are exact for the lattices drawn.

    .venv/bin/python experiments/beam_segments.py --experiment 2 --seeds 900 901 --max-paths 24 96
    .venv/bin/python experiments/beam_segments.py --experiment 2 --density 1.5 2.5 4.0

Prints one Markdown table (rows: max_paths; cells: segment share given a right 1-best / over all),
one per ``--density`` (the simulated recognizer's expected arcs per lattice slot, default the
config's 1.5): do richer lattices hold the long words more often?
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from rescam.config import load_config
from rescam.lexicon.phonemes import romaji_to_phonemes
from rescam.lexicon.pipeline import phoneme_lattices, syllable_lattices, syllable_units, text_units
from rescam.lexicon.recognizer import one_best
from rescam.lexicon.segments import Vocabulary, corpus_segments
from rescam.scenes.simulate import TABLE11_OBJECT_WORDS, simulate_experiment1, simulate_experiment2

LOCATION = ("mae", "ushiro", "migi", "hidari")


def word_units(word: str, vocab: Vocabulary) -> tuple[int, ...]:
    """The syllable-unit ids that spell ``word`` (as the segmenter's vocabulary writes it)."""
    return tuple(vocab.unit_id[u] for u in text_units([word], "syllable")[0])


def spelled_segments(corpus, vocab: Vocabulary, n: int) -> set[tuple[int, ...]]:
    """Unit strings of utterance n's segments."""
    lo, hi = corpus.seg_off[n], corpus.seg_off[n + 1]
    return {vocab.words[w] for w in corpus.seg_word[lo:hi]}


def count(transcripts, best_strings, corpus, vocab, words) -> dict[str, list[int]]:
    """Per word: [scenes saying it, of them 1-best right, 1-best right and a segment, a segment]."""
    out = {w: [0, 0, 0, 0] for w in words}
    phonemes = {w: " ".join(romaji_to_phonemes(w)) for w in words}      # spelled once, not per scene
    units = {w: word_units(w, vocab) for w in words}
    for n, (said, best) in enumerate(zip(transcripts, best_strings)):
        segs = spelled_segments(corpus, vocab, n)
        for w in set(said) & set(words):
            right = phonemes[w] in best
            found = units[w] in segs
            c = out[w]
            c[0] += 1
            c[1] += right
            c[2] += right and found
            c[3] += found
    return out


def run(experiment: int, seeds, max_paths, density: float | None = None) -> dict:
    """``density`` (optional) replaces ``recognizer.density``, the expected arcs per lattice slot."""
    simulate = simulate_experiment2 if experiment == 2 else simulate_experiment1
    words = LOCATION + (TABLE11_OBJECT_WORDS if experiment == 2 else ())
    cfg = load_config()
    if density is not None:
        cfg = cfg.model_copy(update={"recognizer": cfg.recognizer.model_copy(update={"density": density})})
    s = cfg.segmentation
    totals = {m: {w: np.zeros(4, np.int64) for w in words} for m in max_paths}
    n_segments = {m: [] for m in max_paths}
    for seed in seeds:
        scenes = simulate(3, seed)
        phon = phoneme_lattices(scenes, cfg, seed=seed)
        best = [" ".join(one_best(lat)) for lat in phon]
        said = [sc.utterance.transcript.split() for sc in scenes.scenes]
        lats = syllable_lattices(phon, cfg)
        for m in max_paths:
            vocab = Vocabulary(syllable_units())
            corpus = corpus_segments(lats, vocab, max_units=s.max_units, max_paths=m,
                                     acoustic_scale=s.acoustic_scale, lm_scale=s.lm_scale)
            n_segments[m].extend(np.diff(corpus.seg_off).tolist())
            for w, c in count(said, best, corpus, vocab, words).items():
                totals[m][w] += c
    return {"words": words, "counts": totals, "segments": {m: float(np.mean(v)) for m, v in n_segments.items()}}


def table(res) -> str:
    words = res["words"]
    lines = [f"| max_paths | {' | '.join(words)} | segments per utterance |",
             f"|---|{'---|' * len(words)}---|"]
    for m, per in res["counts"].items():
        cells = [f"{c[2] / max(c[1], 1):.2f} / {c[3] / max(c[0], 1):.2f}" for c in (per[w] for w in words)]
        lines.append(f"| {m} | {' | '.join(cells)} | {res['segments'][m]:.0f} |")
    first = next(iter(res["counts"].values()))
    lines.append(f"| (1-best right / scenes) | {' | '.join(f'{first[w][1]} / {first[w][0]}' for w in words)} | |")
    return "\n".join(lines)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--experiment", type=int, choices=(1, 2), default=2)
    ap.add_argument("--seeds", type=int, nargs="+", default=[900, 901])
    ap.add_argument("--max-paths", type=int, nargs="+", default=[24, 96])
    ap.add_argument("--density", type=float, nargs="+", default=[None],
                    help="recognizer.density values, one table each (default: the config's)")
    args = ap.parse_args(argv)
    if any(m < 1 for m in args.max_paths):
        ap.error(f"--max-paths: every value must be >= 1, got {args.max_paths}")
    if any(d is not None and d < 1 for d in args.density):
        ap.error(f"--density: every value must be >= 1 (expected arcs per slot), got {args.density}")
    start = time.perf_counter()
    for d in args.density:
        if d is not None:
            print(f"\nrecognizer.density = {d}\n")
        print(table(run(args.experiment, args.seeds, args.max_paths, d)))
    print(f"\n{time.perf_counter() - start:.0f} s")


if __name__ == "__main__":
    main()
