"""Acceptance runs of the lexicon issue (segmentation quality on seeds no test uses).

Criteria (issue 3, "Done when"):

1. clean Experiment I transcripts, spaces removed: boundary F >= 0.8, and all four location
   words are entries of the learned lexicon in at least 5 of the 10 lists;
2. simulated lattices at the default error rate: each location word has a lexicon entry with
   PAR >= 0.8 in at least 5 of the 10 lists, for at least 3 of the 4 words;
3. both again on a made-up language (other location words, other carrier phrases) that no test
   sees.

Run: ``.venv/bin/python experiments/lexicon_acceptance.py [--seeds 2000 2001 2002] [--quick]``;
writes ``experiments/results/lexicon_acceptance.md`` (and ``.json``).
"""

from __future__ import annotations

import argparse
import json
import platform
import time
from pathlib import Path

import numpy as np

from rescam.config import load_config
from rescam.evaluation.segmentation import par_coverage, segmentation_scores
from rescam.lexicon.pipeline import segment_scenes
from rescam.scenes.simulate import EXPERIMENT1, ConceptSpec, SimulationSpec, simulate

#: A made-up language for criterion 3: four location words and ten carrier patterns.
MADE_UP = SimulationSpec(
    name="made_up_language",
    concepts=(ConceptSpec(word="sute", mean_angle_deg=0, kappa=14),
              ConceptSpec(word="porimu", mean_angle_deg=90, kappa=14),
              ConceptSpec(word="kanedo", mean_angle_deg=180, kappa=14),
              ConceptSpec(word="biwa", mean_angle_deg=270, kappa=14)),
    patterns=("*** tokeru", "*** yomasu", "*** raNgo", "hiromite ***", "gaseki ***",
              "hiromite *** tokeru", "gaseki *** yomasu", "hiromite *** raNgo", "gaseki *** tokeru",
              "*** zumeka"),
    per_concept=19,
)


def _words(spec: SimulationSpec) -> tuple[str, ...]:
    return tuple(c.word for c in spec.concepts)


def run_one(spec: SimulationSpec, seed: int, text: bool, sweeps: int | None) -> dict:
    scenes = simulate(spec, 3, seed)
    overrides = {} if sweeps is None else {"segmentation.sweeps": sweeps}
    cfg = load_config(None, overrides)
    t0 = time.perf_counter()
    lists, seg = segment_scenes(scenes, cfg, seed=seed, text=text)
    seconds = time.perf_counter() - t0
    truth = [sc.utterance.transcript.split() for sc in scenes.scenes]
    words = _words(spec)
    lexicons = [lists.lexicon(k) for k in range(len(lists.words))]
    row = {"spec": spec.name, "seed": seed, "input": "text" if text else "lattices", "seconds": round(seconds, 1),
           "sweeps": seg.chains[0].sweeps_done}
    if text:
        bf = [segmentation_scores(lst, truth).boundary_f for lst in lists.words]
        tf = [segmentation_scores(lst, truth).token_f for lst in lists.words]
        present = {w: sum(w in lex for lex in lexicons) for w in words}
        row.update(boundary_f_mean=float(np.mean(bf)), boundary_f_min=float(np.min(bf)),
                   token_f_mean=float(np.mean(tf)), lists_with_word=present,
                   passed=bool(np.mean(bf) >= 0.8 and min(present.values()) >= 5))
    else:
        cov = par_coverage(words, lexicons, threshold=0.8)
        n_lists = {w: cov[w]["n_lists"] for w in words}
        row.update(lists_with_par08=n_lists, best_entries={w: cov[w]["best_entry"][:3] for w in words},
                   passed=bool(sum(v >= 5 for v in n_lists.values()) >= 3))
    return row


def _table(rows: list[dict]) -> str:
    out = ["| data | input | seed | result | passed | seconds |", "|---|---|---|---|---|---|"]
    for r in rows:
        if r["input"] == "text":
            res = (f"boundary F {r['boundary_f_mean']:.3f} (min list {r['boundary_f_min']:.3f}), token F "
                   f"{r['token_f_mean']:.3f}; lists holding each word: "
                   + ", ".join(f"{w} {n}/10" for w, n in r["lists_with_word"].items()))
        else:
            res = "lists with an entry of PAR >= 0.8: " + ", ".join(
                f"{w} {n}/10" for w, n in r["lists_with_par08"].items())
        out.append(f"| {r['spec']} | {r['input']} | {r['seed']} | {res} | {'yes' if r['passed'] else 'NO'} | "
                   f"{r['seconds']} |")
    return "\n".join(out)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seeds", type=int, nargs="+", default=[2000, 2001, 2002])
    ap.add_argument("--sweeps", type=int, default=None, help="override segmentation.sweeps")
    ap.add_argument("--out", type=Path, default=Path(__file__).parent / "results" / "lexicon_acceptance.md")
    args = ap.parse_args(argv)
    rows = []
    for spec in (EXPERIMENT1, MADE_UP):
        for text in (True, False):
            for seed in args.seeds:
                rows.append(run_one(spec, seed, text, args.sweeps))
                print(json.dumps(rows[-1]), flush=True)
    md = (f"# Lexicon acceptance (issue 3)\n\nMachine: {platform.processor() or platform.machine()}, "
          f"2 cores. Config: defaults (`configs/default.toml`); seeds {args.seeds} (no test uses them). "
          f"Command: `.venv/bin/python experiments/lexicon_acceptance.py`.\n\n{_table(rows)}\n")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(md)
    args.out.with_suffix(".json").write_text(json.dumps(rows, indent=2))
    print(md)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
