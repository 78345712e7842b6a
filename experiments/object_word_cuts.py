"""Where do ReSCAM+O's cut object words come from? The tokens around each true object word.

Issue 5's misses with experiment2_block_beam's setting are mostly long object words learned
in part ('paso' for 'pasokoN', 'riiN' or 'sukurii' for 'sukuriiN'). This script reruns one
grid cell (same seeds, so the same row as the grid's) and reads, in the last iteration's
selected list (the corpus of the final language model) and in the final recognition's word
sequences (Fig. 4C, what eq. (25) is learned from), how each scene that says a true object word
w spells it:

- ``whole``: w is one token of the scene's sequence;
- otherwise the token that starts like w (its first two syllables) and the token after it, as a
  pair ('paso | koN'): the cut, and what the rest of w became.

Scenes where no token starts like w (the recognizer changed its start) are counted apart.

Run from the repository root (one trial: 2-5 minutes on 2 cores)::

    .venv/bin/python experiments/object_word_cuts.py configs/experiment2_block_beam.toml \\
        --condition ch002_del05_two4_lm2_crp01_final_spread_consensus_block20_beam96 --trial 6

It prints a Markdown page (and writes it to ``--out`` when given), with the row's learned object
words (eq. 25) so the rerun can be checked against the stored row.
"""

from __future__ import annotations

import argparse
from collections import Counter
from pathlib import Path

from rescam.grid import cell_inputs
from rescam.inference.iterative import run_algorithm1
from rescam.lexicon.phonemes import romaji_to_phonemes, syllabify


def start_of(word: str, n: int = 2) -> str:
    """The romaji of the first ``n`` syllables of ``word`` ('pasokoN' -> 'paso')."""
    return "".join("".join(s) for s in syllabify(romaji_to_phonemes(word))[:n])


def spellings(sentences, said, word: str) -> tuple[int, int, Counter]:
    """(scenes saying ``word``, of them with it as a token, Counter of 'cut | next' pairs) over
    ``sentences`` (one token list per scene); ``said``: each scene's transcript tokens."""
    head, n, whole, pairs = start_of(word), 0, 0, Counter()
    for sent, truth in zip(sentences, said):
        if word not in truth:
            continue
        n += 1
        if word in sent:
            whole += 1
            continue
        at = [i for i, t in enumerate(sent) if t.startswith(head)]
        if not at:
            pairs["(no token starts with %r)" % head] += 1
            continue
        i = at[0]
        pairs[f"{sent[i]} | {sent[i + 1] if i + 1 < len(sent) else '</s>'}"] += 1
    return n, whole, pairs


def run_cell(config: str, condition: str, trial: int, n_candidates: int = 3):
    """Rerun one ReSCAM+O cell; returns (scenes, selected list of the last iteration, final words,
    learned object words of eq. 25)."""
    cfg, spec, scenes, dseed, seed = cell_inputs(config, condition, "rescam+o", n_candidates, trial)
    if spec.object_words is None:
        raise ValueError(f"{config}: its language has no object words (Experiment II only)")
    result = run_algorithm1(scenes, cfg, "rescam+o", seed=seed, data_seed=dseed)
    return spec, scenes, result.iterations[-1].sentences, result.final_words, result.final.metrics["object_words"]


def page(args, spec, scenes, selected, final, learned) -> str:
    said = [sc.utterance.transcript.split() for sc in scenes.scenes]
    lines = [f"# Object-word cuts: {args.config}, condition {args.condition or '-'}, trial {args.trial}", "",
             f"eq. (25)'s object words of the rerun: {learned}", ""]
    for name, sentences in (("last iteration's selected list", selected), ("final recognition", final)):
        lines += [f"## {name}", "", "| word | scenes | whole | cut as (token | next), commonest first |",
                  "|---|---|---|---|"]
        for w in spec.object_words:
            n, whole, pairs = spellings(sentences, said, w)
            cuts = ", ".join(f"{p} ({c})" for p, c in pairs.most_common(6))
            lines.append(f"| {w} | {n} | {whole} | {cuts} |")
        lines.append("")
    return "\n".join(lines)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("config")
    ap.add_argument("--condition", default="")
    ap.add_argument("--trial", type=int, default=0)
    ap.add_argument("--candidates", type=int, default=3)
    ap.add_argument("--out", type=Path, default=None)
    args = ap.parse_args(argv)
    if args.trial < 0:
        ap.error(f"--trial: must be >= 0, got {args.trial}")
    spec, scenes, selected, final, learned = run_cell(args.config, args.condition, args.trial, args.candidates)
    text = page(args, spec, scenes, selected, final, learned)
    if args.out is not None:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(text + "\n")
    print(text)


if __name__ == "__main__":
    main()
