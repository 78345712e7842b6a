"""Which of the K lists does eq. (16) select, and what words do the others learn?

The Experiment I grid found the MI methods learning location words as fragments ('dari', 'hida'
for 'hidari') more often than the one-list methods, and ReSCAM+O (Experiment II) learning object
words glued to the particle before the location word. `experiments/mi_fragments.py` tested the
explanation on hand-made lists; this script looks at the real pipeline. It reruns one cell of an
experiment grid (same seeds, so the same row as the grid's) and, at every iteration of
Algorithm 1, reports for each of the K lists: its I^R (eq. 16; ReSCAM+O: I^O + I^R), the
location words of its point estimate, how many of the true location words they contain exactly,
and which list was selected; with ReSCAM+O also each list's object word for every category
(eq. 25) and how many of them are the true words.

Beside eq. (16) as the paper writes it (a sum over *scenes* n of phi_{s,n} N_s log(...)), the
page scores every list, from the same draws, by two other readings of "the mutual information
between concepts and location words", to see whether the choice of list hangs on the formula
(none of them is used for selection; Algorithm 1 runs as configured):

- ``types``: the mutual information of the joint p(w, s) = N_s phi_s(w) over word *types*
  (the list's real words, normalised), the first line of eq. (16) summed over (w, s) pairs;
- ``plug-in``: the mutual information of the scenes' (C_n, w_{n z_n}) pairs, counted per draw.

Each is a posterior mean over draws, as ``iterative.selection = "types"`` / ``"plugin"`` would
compute it (``rescam.inference.mutual_information``).

Run from the repository root (one trial: about 1-3 minutes on 2 cores)::

    .venv/bin/python experiments/list_selection.py configs/experiment1_per.toml \\
        --condition per010 --method rescam --candidates 3 --trial 1 \\
        [--out experiments/results/list_selection/per010_rescam_j3_t1.md]

It prints a Markdown page and writes it to ``--out`` (default under
``experiments/results/list_selection/``), with the numbers behind it in a ``.json`` beside it.
``--summarise DIR`` reads every ``.json`` in DIR and writes ``DIR/summary.md``: per run, how
often each score picks a list with every true word exact; for ReSCAM+O runs also issue 5's bar
(every location word exact, mean object PAR >= 0.85) at the last iteration: met by the final
estimate, by the selected list, and by how many of the K lists (``object_summary``).
"""

from __future__ import annotations

import argparse
import datetime
import json
from pathlib import Path

import numpy as np

from rescam.evaluation.experiment2 import OBJECT_PAR_BAR, meets_object_bar
from rescam.grid import cell_inputs
from rescam.inference.estimate import point_estimate
from rescam.inference.fit import draws
from rescam.inference.iterative import list_scores, run_algorithm1
from rescam.lexicon.phonemes import phoneme_accuracy

OUT_DIR = Path("experiments/results/list_selection")


def list_estimates(fit, vocabs, partition: str) -> list:
    """The point estimate of every list k (``rescam.inference.estimate.point_estimate``)."""
    return [point_estimate(draws(fit, k)[0], vocabs[k], partition) for k in range(len(vocabs))]


def list_words(fit, vocabs, partition: str) -> list[list[str]]:
    """Per list k, the location words (argmax phi_s) of its point estimate."""
    return [list(e.location_words) for e in list_estimates(fit, vocabs, partition)]


def other_scores(fit, ids, vocabs) -> dict[str, list[float]]:
    """Per list, the ``types`` and ``plug-in`` scores from its draws (``iterative.selection``);
    NaN for ReSCAM+O, which selects by I^O + I^R only."""
    if "C_O" in fit.samples:
        return {"types": [float("nan")] * len(vocabs), "plug-in": [float("nan")] * len(vocabs)}
    return {"types": list_scores(fit, ids, "types", vocabs), "plug-in": list_scores(fit, ids, "plugin", vocabs)}


def _pick(values) -> int | None:
    """Index of the largest score; None when the scores are NaN (not computed)."""
    values = np.asarray(values, float)
    return None if np.all(np.isnan(values)) else int(np.nanargmax(values))


def exact_count(words, true_words) -> int:
    return sum(w in words for w in true_words)


def object_par(words, true_objects) -> float:
    """Mean phoneme accuracy of one list's eq. (25) words against the true object words, category
    by category (Table 12's object PAR, as ``metrics.json`` computes it for the final estimate)."""
    return float(np.mean([phoneme_accuracy(w, t) for w, t in zip(words, true_objects)]))


def run_cell(config: str, condition: str, method: str, n_candidates: int, trial: int):
    """Rerun one grid cell; returns (iteration records, final location words, true words)."""
    cfg, spec, scenes, dseed, seed = cell_inputs(config, condition, method, n_candidates, trial)
    true_words = [c.word for c in spec.concepts]
    true_objects = list(spec.object_words or ())
    records = []

    def on_lists(g, fit, ids, vocabs, scores, k):
        est = list_estimates(fit, vocabs, cfg.estimate.partition)
        words = [list(e.location_words) for e in est]
        rec = {"iteration": g, "scores": [float(x) for x in scores], "selected": k, "words": words,
               "exact": [exact_count(w, true_words) for w in words], **other_scores(fit, ids, vocabs)}
        if "C_O" in fit.samples:    # ReSCAM+O: category o's word (eq. 25) against the true word of o
            objects = [list(e.object_words) for e in est]
            rec["object_words"] = objects
            rec["object_exact"] = [sum(a == b for a, b in zip(o, true_objects)) for o in objects]
            rec["object_par"] = [object_par(o, true_objects) for o in objects]
        records.append(rec)

    result = run_algorithm1(scenes, cfg, method, seed=seed, data_seed=dseed, on_lists=on_lists)
    return records, list(result.final.metrics["location_words"]), true_words, result.final.metrics.get("object_par")


def _iteration_md(rec, n_true: int) -> list[str]:
    order = np.argsort(rec["scores"])[::-1]
    objects = "object_words" in rec
    lines = [f"### Iteration {rec['iteration']} (selected: list {rec['selected']})", "",
             f"| list | I^R eq. (16) (ReSCAM+O: I^O + I^R) | types | plug-in | exact (of {n_true}) | location words |"
             + (" object words exact | object words (eq. 25, per category) |" if objects else ""),
             "|---|---|---|---|---|---|" + ("---|---|" if objects else "")]
    for k in order:
        mark = " **selected**" if k == rec["selected"] else ""
        lines.append(f"| {k}{mark} | {rec['scores'][k]:.3f} | {rec['types'][k]:.3f} | {rec['plug-in'][k]:.3f} | "
                     f"{rec['exact'][k]} | {' '.join(rec['words'][k])} |"
                     + (f" {rec['object_exact'][k]} | {' '.join(rec['object_words'][k])} |" if objects else ""))
    return lines + [""]


def summary_rows(records, n_true: int) -> list[str]:
    """Per iteration: the exact count of the selected list (eq. 16 unless the config's
    ``iterative.selection`` says otherwise) and of the lists the other scores would pick, the best
    exact count among the lists, how many lists reach all true words, and how far eq. (16) puts
    the selected list above the best of those."""
    lines = ["| iteration | exact: selected (by iterative.selection) | exact: types | exact: plug-in | best exact | "
             "lists with all exact | I^R selected - best-exact list's |", "|---|---|---|---|---|---|---|"]
    for rec in records:
        ex, sc = np.asarray(rec["exact"]), np.asarray(rec["scores"])
        best = int(ex.max())
        top = int(np.argmax(np.where(ex == best, sc, -np.inf)))
        picks = [_pick(rec[name]) for name in ("types", "plug-in")]
        alt = ["-" if i is None else int(ex[i]) for i in picks]
        lines.append(f"| {rec['iteration']} | {ex[rec['selected']]} | {alt[0]} | {alt[1]} | {best} | "
                     f"{int(np.sum(ex == n_true))} | {sc[rec['selected']] - sc[top]:.3f} |")
    return lines


def write_page(args, records, final_words, true_words) -> str:
    n_true = len(true_words)
    head = [f"# List selection: {args.config}, condition {args.condition or '-'}, {args.method}, "
            f"J = {args.candidates}, trial {args.trial}", "",
            f"- true location words: {' '.join(true_words)}",
            f"- final location words (Fig. 4C): {' '.join(final_words)} "
            f"({exact_count(final_words, true_words)} of {n_true} exact)",
            f"- written {datetime.date.today().isoformat()} by `experiments/list_selection.py`", "",
            "## Per iteration", "", *summary_rows(records, n_true), "", "## Every list", ""]
    body = [line for rec in records for line in _iteration_md(rec, n_true)]
    return "\n".join(head + body) + "\n"


SCORES = (("eq. (16)", "scores"), ("types", "types"), ("plug-in", "plug-in"))


def summarise(directory: Path) -> str:
    """Per run (one .json of this script): iterations (of G) in which the list each score would
    pick has every true word exact, that count at the last iteration, and the lists with every
    word exact per iteration (mean)."""
    lines = ["| run | final words exact | " + " | ".join(f"all exact: {n}" for n, _ in SCORES) +
             " | at iteration G: " + " / ".join(n for n, _ in SCORES) + " | lists all exact (mean of K) |",
             "|---|---|" + "---|" * len(SCORES) + "---|---|"]
    for path in sorted(directory.glob("*.json")):
        run = json.loads(path.read_text())
        n_true, its = len(run["true_words"]), run["iterations"]
        picks = {name: [None if i is None else it["exact"][i] == n_true for it in its for i in [_pick(it[key])]]
                 for name, key in SCORES}
        lines.append(f"| {path.stem} | {exact_count(run['final_words'], run['true_words'])}/{n_true} | "
                     + " | ".join("-" if v[0] is None else f"{sum(v)}/{len(v)}" for v in picks.values()) + " | "
                     + " / ".join("-" if v[-1] is None else ("yes" if v[-1] else "no") for v in picks.values())
                     + " | "
                     + f"{np.mean([sum(e == n_true for e in it['exact']) for it in its]):.1f} |")
    return "\n".join(lines) + "\n"


def object_summary(directory: Path) -> str:
    """Per ReSCAM+O run: issue 5's bar (every location word exact, mean object PAR >= 0.85) for the
    final estimate (Fig. 4C), for the list selected at the last iteration G, and how many of the K
    lists at G meet it, have every location word exact, or have object PAR >= 0.85 (each list's
    own point estimate). A bar met by some list at G but not by the selected one is a selection
    miss; met by none, no selection rule at G could meet it."""
    lines = ["| run | final: the bar | selected at G: the bar | lists at G: the bar | lists at G: locations exact | "
             "lists at G: object PAR >= 0.85 | object PAR at G: selected / best list |", "|---|---|---|---|---|---|---|"]
    for path in sorted(directory.glob("*.json")):
        run = json.loads(path.read_text())
        last = run["iterations"][-1]
        if "object_par" not in last:
            continue
        n_true, K = len(run["true_words"]), len(last["exact"])
        loc = np.asarray(last["exact"]) == n_true
        obj = np.asarray(last["object_par"]) >= OBJECT_PAR_BAR
        k = last["selected"]
        final = meets_object_bar(run["final_words"], run["true_words"], run.get("final_object_par"))
        lines.append(f"| {path.stem} | {'yes' if final else 'no'} | {'yes' if loc[k] and obj[k] else 'no'} | "
                     f"{int(np.sum(loc & obj))}/{K} | {int(np.sum(loc))}/{K} | {int(np.sum(obj))}/{K} | "
                     f"{last['object_par'][k]:.3f} / {max(last['object_par']):.3f} |")
    return "\n".join(lines) + "\n" if len(lines) > 2 else ""


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("config", nargs="?")
    ap.add_argument("--condition", default="")
    ap.add_argument("--method", default="rescam")
    ap.add_argument("--candidates", type=int, default=3)
    ap.add_argument("--trial", type=int, default=0)
    ap.add_argument("--out", type=Path, default=None)
    ap.add_argument("--summarise", type=Path, default=None, metavar="DIR",
                    help="write DIR/summary.md from the .json files in DIR (no run)")
    args = ap.parse_args(argv)
    if args.summarise is not None:
        table = summarise(args.summarise)
        objects = object_summary(args.summarise)
        if objects:
            table += "\n## ReSCAM+O: issue 5's bar at the last iteration\n\n" + objects
        (args.summarise / "summary.md").write_text("# List selection: summary\n\n" + table)
        print(table)
        return
    if args.config is None:
        ap.error("config: required unless --summarise is given")
    records, final_words, true_words, final_object_par = run_cell(args.config, args.condition, args.method,
                                                                  args.candidates, args.trial)
    page = write_page(args, records, final_words, true_words)
    out = args.out or OUT_DIR / (f"{Path(args.config).stem}_{args.condition or 'main'}_{args.method}_"
                                 f"j{args.candidates}_t{args.trial}.md")
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(page)
    out.with_suffix(".json").write_text(json.dumps({"config": args.config, "condition": args.condition,
                                                    "method": args.method, "candidates": args.candidates,
                                                    "trial": args.trial, "true_words": true_words,
                                                    "final_words": final_words,
                                                    "final_object_par": final_object_par, "iterations": records}))
    print(page)


if __name__ == "__main__":
    main()
