"""The final LM from the selected list (the paper) or from all K lists pooled, on the same run.

At the last iteration the segmenter's K chains are often split between two self-consistent
forms of a word ('pasokoN' whole in 3 chains, 'paso koN' in 7; ``experiments/fragment_posterior.py
--cell``), and the final recognition (Fig. 4C) reads only the selected list's lexicon and LM: a
form the selected list lacks cannot be recognised at all. ``iterative.final_lm = "lists"``
(``rescam.inference.iterative.pooled_corpus``) builds the final class 3-gram from all K lists of
iteration G instead, each with its own location and object words, as the average over the
segmenter's K draws.

This script reruns one grid cell (same seeds, so the same row as the grid's), keeps what the
last iteration held, and computes the final iteration both ways from the same Algorithm 1 run,
so the two differ only in the final LM's corpus. Where the condition sets
``iterative.final_unglue``, ``final_unglue_scope = "lists"`` or ``final_object_words``, the finals
``unglued``, ``pooled`` and ``objects`` add one step each (:func:`final_settings`;
``rescam.inference.glue``). Per trial it writes a JSON file with the finals' words and scores;
``--summarise DIR`` pairs them (issue 5's bar, McNemar's exact test, Wilcoxon on the object PAR;
selected against lists, then each final against the next) into ``DIR/summary.md``.

Run from the repository root (one trial: about the grid's time per trial plus one final)::

    .venv/bin/python experiments/final_lm.py configs/experiment2_block_beam.toml \\
        --condition ch002_del05_two4_lm2_crp01_final_spread_consensus_block20_beam96 \\
        --method rescam+o --candidates 3 --trials 0 10
    .venv/bin/python experiments/final_lm.py --summarise experiments/results/final_lm

A trial whose JSON exists is skipped, so a stopped run resumes.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
from scipy.stats import binomtest, wilcoxon

from rescam.evaluation.experiment2 import meets_object_bar
from rescam.grid import cell_inputs
from rescam.inference.iterative import final_iteration, get_method, pooled_corpus, run_algorithm1, update_lm
from rescam.lexicon.pipeline import phoneme_lattices

OUT_DIR = Path("experiments/results/final_lm")
FINALS = ("selected", "lists")
LATER_FINALS = ("unglued", "pooled", "objects")     # final_settings' names, in order
KEYS = ("location_words", "object_words", "object_par", "ari", "par", "reference_accuracy", "n_concepts")


def scores(metrics: dict, true_words: list[str]) -> dict:
    """The row values of one final estimate, and issue 5's bar (every true location word learned,
    mean object PAR >= 0.85; ``rescam.evaluation.experiment2.meets_object_bar``)."""
    row = {k: metrics.get(k) for k in KEYS}
    row["locations_exact"] = all(w in row["location_words"] for w in true_words)
    row["bar"] = meets_object_bar(row["location_words"], true_words, row["object_par"])
    return row


def final_settings(it) -> dict[str, tuple[int, str, int]]:
    """The pooled finals a condition's ``[iterative]`` asks for: name -> (``final_unglue``,
    ``final_unglue_scope``, ``final_object_words``). Always "lists"; "unglued" (each list's own
    free words) with ``final_unglue``; "pooled" (free words of any list) with scope "lists"; and
    "objects" (the condition's own settings) with ``final_object_words``. Each adds to the one
    before it, so consecutive finals pair to show what each step changes."""
    finals = {"lists": (0, "list", 0)}
    if it.final_unglue:
        finals["unglued"] = (it.final_unglue, "list", 0)
    if it.final_unglue and it.final_unglue_scope == "lists":
        finals["pooled"] = (it.final_unglue, "lists", 0)
    if it.final_object_words:
        finals["objects"] = (it.final_unglue, it.final_unglue_scope, it.final_object_words)
    return finals


def run_cell(config: str, condition: str, method: str, n_candidates: int, trial: int) -> dict:
    """Run Algorithm 1 on one cell with the selected list's final LM, then the final iteration
    again with the K lists of iteration G pooled; both finals' :func:`scores`. The later finals
    the condition asks for (:func:`final_settings`: ``unglued``, ``pooled``, ``objects``) from
    the same run, each with its steps of ``rescam.inference.glue``."""
    inp = cell_inputs(config, condition, method, n_candidates, trial)
    finals = final_settings(inp.cfg.iterative)
    cfg = inp.cfg.model_copy(update={"iterative": inp.cfg.iterative.model_copy(
        update={"final_lm": "selected", "final_unglue": 0, "final_object_words": 0})})
    G, last = cfg.iterative.iterations, {}

    def on_segmented(g, seg):
        if g == G:
            last["lists"] = seg.lists().words

    def on_lists(g, fit, ids, vocabs, scores_, k):
        if g == G:
            last.update(fit=fit, ids=ids, vocabs=vocabs)

    m = get_method(method)
    result = run_algorithm1(inp.scenes, cfg, m, seed=inp.seed, data_seed=inp.data_seed,
                            on_segmented=on_segmented, on_lists=on_lists)
    phon = phoneme_lattices(inp.scenes, cfg, seed=inp.data_seed)
    true_words = [c.word for c in inp.spec.concepts]
    record = {"config": config, "condition": condition, "method": method, "candidates": n_candidates,
              "trial": trial, "true_words": true_words, "seconds": result.seconds,
              "selected": scores(result.final.metrics, true_words)}
    arrays = inp.scenes.to_arrays()
    for name, (n, scope, objects) in finals.items():
        sentences, loc, obj, K = pooled_corpus(last["fit"], last["ids"], last["vocabs"], last["lists"], m,
                                               unglue=n, partition=cfg.estimate.partition, scope=scope,
                                               objects=objects)
        lm, words = update_lm(sentences, loc, cfg, m, obj)
        final, _ = final_iteration(phon, arrays, inp.scenes, cfg, m, lm, words, sentences, K, inp.seed)
        record[name] = scores(final.metrics, true_words)
    return record


def summarise(directory: Path) -> str:
    """A Markdown page pairing the finals over every trial JSON in ``directory``, one section per
    (config, method, J): selected against lists, and lists against unglued where the runs have it."""
    runs = [json.loads(p.read_text()) for p in directory.glob("*.json")]
    if not runs:
        raise SystemExit(f"{directory}: no trial JSON files")
    groups: dict[str, list[dict]] = {}
    for r in sorted(runs, key=lambda r: (r["config"], r["method"], r["candidates"], r["trial"])):
        groups.setdefault(f"{Path(r['config']).stem}, {r['method']}, J = {r['candidates']}", []).append(r)
    sections = []
    for name, group in groups.items():
        sections.append(f"## {name}\n\n{pair_table(group)}")
        names = [f for f in FINALS + LATER_FINALS if all(f in r for r in group)]
        for fa, fb in zip(names[1:], names[2:]):
            sections.append(f"### {name}: {fa} against {fb}\n\n{pair_table(group, (fa, fb))}")
    return "\n".join(sections)


def pair_table(runs: list[dict], finals: tuple[str, str] = FINALS) -> str:
    """Per trial the two finals' bar, location words and object PAR; then the paired counts."""
    fa, fb = finals
    lines = [f"| trial | the bar: {fa} / {fb} | location words: {fa} / {fb} | object PAR: {fa} / {fb} |",
             "|---|---|---|---|"]
    for r in runs:
        a, b = r[fa], r[fb]
        lines.append(f"| {r['trial']} | {'yes' if a['bar'] else 'no'} / {'yes' if b['bar'] else 'no'} | "
                     f"{' '.join(a['location_words'])} / {' '.join(b['location_words'])} | "
                     f"{a['object_par'] or 0:.3f} / {b['object_par'] or 0:.3f} |")
    bar = np.array([[r[f]["bar"] for f in finals] for r in runs])
    par = np.array([[r[f]["object_par"] or 0.0 for f in finals] for r in runs])
    gain, lose = int(np.sum(~bar[:, 0] & bar[:, 1])), int(np.sum(bar[:, 0] & ~bar[:, 1]))
    p_bar = binomtest(gain, gain + lose).pvalue if gain + lose else 1.0
    diff = par[:, 1] - par[:, 0]
    p_par = wilcoxon(diff).pvalue if np.any(diff != 0) else 1.0
    lines += ["", f"- Trials: {len(runs)}. The bar: {fa} {int(bar[:, 0].sum())}, {fb} {int(bar[:, 1].sum())} "
              f"({gain} gain, {lose} lose; McNemar's exact p = {p_bar:.3g}).",
              f"- Mean object PAR: {fa} {par[:, 0].mean():.3f}, {fb} {par[:, 1].mean():.3f} (higher in "
              f"{int(np.sum(diff > 0))}, lower in {int(np.sum(diff < 0))}; Wilcoxon p = {p_par:.3g})."]
    for f in finals:
        exact = sum(r[f]["locations_exact"] for r in runs)
        lines.append(f"- {f}: every location word exact in {exact}; mean ARI "
                     f"{np.mean([r[f]['ari'] for r in runs]):.3f}, PAR {np.mean([r[f]['par'] for r in runs]):.3f}, "
                     f"reference accuracy {np.mean([r[f]['reference_accuracy'] for r in runs]):.3f}.")
    return "\n".join(lines) + "\n"


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("config", nargs="?")
    ap.add_argument("--condition", default="")
    ap.add_argument("--method", default="rescam+o")
    ap.add_argument("--candidates", type=int, default=3)
    ap.add_argument("--trials", type=int, nargs=2, default=(0, 1), metavar=("FIRST", "STOP"),
                    help="trials FIRST .. STOP-1")
    ap.add_argument("--out", type=Path, default=OUT_DIR, help="directory of the per-trial JSON files")
    ap.add_argument("--summarise", type=Path, default=None, metavar="DIR",
                    help="write DIR/summary.md from the .json files in DIR (no run)")
    args = ap.parse_args(argv)
    if args.summarise is not None:
        page = "# Final LM: the selected list against the K lists pooled\n\n" + summarise(args.summarise)
        (args.summarise / "summary.md").write_text(page)
        print(page)
        return
    if args.config is None:
        ap.error("config: required unless --summarise is given")
    args.out.mkdir(parents=True, exist_ok=True)
    for trial in range(*args.trials):
        path = args.out / f"{Path(args.config).stem}_{args.method}_j{args.candidates}_t{trial}.json"
        if path.exists():
            continue
        record = run_cell(args.config, args.condition, args.method, args.candidates, trial)
        path.write_text(json.dumps(record, indent=1))
        a, b = record["selected"], record["lists"]
        c = next(record[f] for f in reversed(FINALS + LATER_FINALS) if f in record)    # the last final
        print(f"trial {trial}: bar {a['bar']} -> {b['bar']} -> {c['bar']}; object PAR {a['object_par']:.3f} -> "
              f"{b['object_par']:.3f} -> {c['object_par']:.3f}; {' '.join(c['location_words'])}", flush=True)


if __name__ == "__main__":
    main()
