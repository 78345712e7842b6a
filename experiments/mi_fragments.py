"""Does eq. (16) prefer a list that splits word fragments off noisy location words?

The Experiment I grid found that the MI methods (MI, ReSCAM) learn more location words only as a
part of themselves ('dari' for 'hidari') than the one-list methods. The explanation offered in
docs/algorithm1.md: when recognition errors spread a word's tokens over several variants, a
fragment that the variants share is more concentrated per concept than any whole variant, and
I^R (eq. 16) rewards concentration. This script tests that claim on its own, without the
recognizer and the segmenter:

- scenes: ``simulate(EXPERIMENT1, J, seed)`` (Tables 4-6), with the transcripts as word lists;
- noise: each location-word token, with probability ``q``, has one of its syllables replaced by
  another syllable (uniform position, uniform over ``POOL``);
- list **whole**: the (possibly corrupted) location word is one word;
- list **split**: every location-word token is split after its first syllable ('hi dari',
  'u shiro', 'mi gi', 'ma e'), so an error in the first syllable leaves the rest intact;
- both lists are fitted together, as Algorithm 1 fits its K lists (``learn_concepts``: Table 8
  lengths, ``iterative.chains`` chains, one padded vocabulary), and scored by ``list_scores``
  (eq. 16, posterior mean). The seed of the fit is the scene seed.

Run from the repository root (about 2 minutes on 2 cores)::

    .venv/bin/python experiments/mi_fragments.py [--seeds 8] [--first-seed 500] [--out FILE]

It prints a Markdown table and writes it to ``experiments/results/mi_fragments.md``.
"""

from __future__ import annotations

import argparse
import datetime
from pathlib import Path

import numpy as np

from rescam.config import load_config
from rescam.inference.iterative import learn_concepts, list_scores, padded_arrays
from rescam.scenes.simulate import EXPERIMENT1, simulate

SYLLABLES = {"mae": ("ma", "e"), "ushiro": ("u", "shi", "ro"), "migi": ("mi", "gi"), "hidari": ("hi", "da", "ri")}
POOL = ("a", "i", "u", "e", "o", "ka", "ki", "ku", "ko", "sa", "shi", "su", "ta", "chi", "na", "ni",
        "ha", "fu", "ma", "mi", "mo", "ra", "ri", "ro", "da", "de", "ga", "gi", "go", "ba")


def corrupt(syllables: tuple[str, ...], rng: np.random.Generator) -> list[str]:
    """One syllable replaced by a different syllable of POOL."""
    out = list(syllables)
    i = int(rng.integers(len(out)))
    out[i] = str(rng.choice([p for p in POOL if p != out[i]]))
    return out


def make_lists(scenes, q: float, rng: np.random.Generator) -> tuple[list, list]:
    """(whole, split) word lists of the scenes' transcripts under location-word noise ``q``."""
    whole, split = [], []
    for sc in scenes.scenes:
        loc = sc.truth.location_word
        sylls = corrupt(SYLLABLES[loc], rng) if rng.random() < q else list(SYLLABLES[loc])
        words = sc.utterance.transcript.split()
        i = words.index(loc)
        whole.append(words[:i] + ["".join(sylls)] + words[i + 1:])
        split.append(words[:i] + [sylls[0], "".join(sylls[1:])] + words[i + 1:])
    return whole, split


def score(scenes, lists, cfg, seed: int) -> list[float]:
    arrays = scenes.to_arrays()
    ids, mask, vocabs = padded_arrays(lists, cfg)
    return list_scores(learn_concepts(arrays, cfg, ids, mask, vocabs, seed=seed), ids)


def run(args) -> str:
    cfg = load_config(None)
    rows = []
    for q in args.noise:
        diffs = []
        for seed in range(args.first_seed, args.first_seed + args.seeds):
            scenes = simulate(EXPERIMENT1, args.candidates, seed, None)
            whole, split = make_lists(scenes, q, np.random.default_rng(seed))
            i_whole, i_split = score(scenes, [whole, split], cfg, seed)
            diffs.append((i_whole, i_split))
            print(f"q={q} seed={seed}: I^R whole {i_whole:.3f}, split {i_split:.3f}", flush=True)
        d = np.array(diffs)
        rows.append([f"{q:.1f}", f"{d[:, 0].mean():.3f} ± {d[:, 0].std(ddof=1):.3f}",
                     f"{d[:, 1].mean():.3f} ± {d[:, 1].std(ddof=1):.3f}",
                     f"{np.mean(d[:, 1] - d[:, 0]):+.3f}", f"{int(np.sum(d[:, 1] > d[:, 0]))}/{len(d)}"])
    head = ["q (location-word noise)", "I^R whole", "I^R split", "mean split - whole", "split selected"]
    table = "\n".join(["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
                      + ["| " + " | ".join(r) + " |" for r in rows])
    return (f"## Eq. (16) on whole vs split location words\n\n"
            f"{datetime.datetime.now(datetime.timezone.utc):%Y-%m-%d %H:%M} UTC; "
            f"`experiments/mi_fragments.py --seeds {args.seeds} --first-seed {args.first_seed}`; "
            f"J = {args.candidates}; scene, noise and fit seed = {args.first_seed}..{args.first_seed + args.seeds - 1}.\n\n"
            f"{table}\n\n"
            "I^R: eq. (16), posterior mean over the draws, as `list_scores` gives it to Algorithm 1; "
            "mean ± sd over the seeds. 'split selected': seeds where the split list has the larger I^R, "
            "i.e. where Algorithm 1 would keep the fragments.\n")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seeds", type=int, default=8)
    ap.add_argument("--first-seed", type=int, default=500)
    ap.add_argument("--candidates", type=int, default=3)
    ap.add_argument("--noise", type=float, nargs="+", default=[0.0, 0.1, 0.2, 0.3])
    ap.add_argument("--out", type=Path, default=Path(__file__).parent / "results" / "mi_fragments.md")
    args = ap.parse_args(argv)
    text = run(args)
    print(text)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
