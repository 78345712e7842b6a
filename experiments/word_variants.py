"""How is one true location word segmented in each of the K lists, iteration by iteration?

Reruns one ReSCAM cell of Experiment I (the grid's seeds, so the grid's row) and, through
``run_algorithm1``'s ``on_lists`` hook, reads for every list at every iteration the location word
w_{n z_n} (posterior mode) of each scene whose true word is ``--word``. It prints, per list, the
two commonest of those words, and at the end, per word type: in how many of the G x K lists it is
the commonest, the most scenes it holds in any list, and how often eq. (16) selected a list where
it is the commonest. This is the per-word view of ``experiments/list_selection.py``.

Run from the repository root (one trial: 1-3 minutes on 2 cores)::

    .venv/bin/python experiments/word_variants.py --candidates 3 --trial 13 --word hidari
"""

from __future__ import annotations

import argparse
from collections import Counter, defaultdict

from rescam.config import load_config
from rescam.inference.iterative import run_algorithm1, scene_location_words
from rescam.trial import trial_scenes


def tally(records: list[tuple[int, int, bool, list[tuple[str, int]]]]) -> list[tuple[str, int, int, int]]:
    """From per-list records (iteration, list, selected, the target scenes' (word, count) commonest
    first), per word type: (word, lists where commonest, most scenes in one list, selected lists
    where commonest), the commonest in most lists first (ties: as first seen)."""
    top_in, most, selected = Counter(), defaultdict(int), Counter()
    for _, _, chosen, counts in records:
        top_in[counts[0][0]] += 1
        selected[counts[0][0]] += bool(chosen)
        for w, c in counts:
            most[w] = max(most[w], c)
    return [(w, n, most[w], selected[w]) for w, n in top_in.most_common()]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--candidates", type=int, default=3)
    ap.add_argument("--trial", type=int, required=True)
    ap.add_argument("--word", default="hidari")
    ap.add_argument("--base-seed", type=int, default=0)
    ap.add_argument("--config", default="configs/default.toml")
    args = ap.parse_args()

    cfg = load_config(args.config)
    _, scenes, dseed, seed = trial_scenes("rescam", args.candidates, args.trial, args.base_seed, None, 19)
    target = [n for n, s in enumerate(scenes.scenes) if s.truth.location_word == args.word]
    if not target:
        raise SystemExit(f"--word: no scene says {args.word!r}")
    records = []

    def on_lists(g, fit, ids, vocabs, scores, k):
        for j in range(len(scores)):
            words = scene_location_words(fit, j, ids, vocabs[j])     # once per list, not per scene
            counts = Counter(words[n] for n in target).most_common()
            records.append((g, j, j == k, counts))
            shown = ", ".join(f"{w} {c}" for w, c in counts[:2])
            print(f"| {g} | {j}{' (selected)' if j == k else ''} | {scores[j]:.3f} | {shown} |")

    print(f"ReSCAM, J = {args.candidates}, trial {args.trial} (seed {seed}, data seed {dseed}): "
          f"the {len(target)} scenes saying {args.word!r}\n")
    print("| iteration | list | I^R | commonest location words of those scenes |\n|---|---|---|---|")
    res = run_algorithm1(scenes, cfg, "rescam", seed=seed, data_seed=dseed, on_lists=on_lists)
    print("\n| word | lists where commonest | most scenes in one list | selected lists where commonest |")
    print("|---|---|---|---|")
    for row in tally(records):
        print("| " + " | ".join(map(str, row)) + " |")
    print(f"\nfinal location words: {list(res.final.metrics['location_words'])}, ARI {res.final.metrics['ari']:.3f}")


if __name__ == "__main__":
    main()
