"""Which of the K lists does eq. (16) select, and what words do the others learn?

The Experiment I grid found the MI methods learning location words as fragments ('dari', 'hida'
for 'hidari') more often than the one-list methods, and ReSCAM+O (Experiment II) learning object
words glued to the particle before the location word. `experiments/mi_fragments.py` tested the
explanation on hand-made lists; this script looks at the real pipeline. It reruns one cell of an
experiment grid (same seeds, so the same row as the grid's) and, at every iteration of
Algorithm 1, reports for each of the K lists: its I^R (eq. 16; ReSCAM+O: I^O + I^R), the
location words of its point estimate, how many of the true location words they contain exactly,
and which list was selected.

Beside eq. (16) as the paper writes it (a sum over *scenes* n of phi_{s,n} N_s log(...)), the
page scores every list, from the same draws, by two other readings of "the mutual information
between concepts and location words", to see whether the choice of list hangs on the formula
(none of them is used for selection; Algorithm 1 runs as configured):

- ``types``: the mutual information of the joint p(w, s) = N_s phi_s(w) over word *types*
  (the list's real words, normalised), the first line of eq. (16) summed over (w, s) pairs;
- ``plug-in``: the mutual information of the scenes' (C_n, w_{n z_n}) pairs, counted per draw
  (``sklearn.metrics.mutual_info_score``).

Each is a posterior mean over draws.

Run from the repository root (one trial: about 1-3 minutes on 2 cores)::

    .venv/bin/python experiments/list_selection.py configs/experiment1_per.toml \\
        --condition per010 --method rescam --candidates 3 --trial 1 \\
        [--out experiments/results/list_selection/per010_rescam_j3_t1.md]

It prints a Markdown page and writes it to ``--out`` (default under
``experiments/results/list_selection/``), with the numbers behind it in a ``.json`` beside it.
"""

from __future__ import annotations

import argparse
import datetime
import json
from pathlib import Path

import numpy as np
from sklearn.metrics import mutual_info_score

from rescam.grid import load_experiment
from rescam.inference.estimate import point_estimate
from rescam.inference.fit import draws
from rescam.inference.iterative import run_algorithm1
from rescam.scenes.simulate import EXPERIMENT1, simulate
from rescam.trial import data_seed, trial_seed

OUT_DIR = Path("experiments/results/list_selection")


def list_words(fit, vocabs, partition: str) -> list[list[str]]:
    """Per list k, the location words (argmax phi_s) of its point estimate."""
    return [list(point_estimate(draws(fit, k)[0], vocabs[k], partition).location_words)
            for k in range(len(vocabs))]


def type_mutual_information(C, phi, real) -> float:
    """``types``: MI of p(w, s) proportional to N_s phi_s(w) over the real words (module docstring)."""
    C, phi = np.asarray(C), np.asarray(phi, np.float64)[:, :, np.asarray(real)]
    D, N = C.shape
    share = np.stack([np.bincount(c, minlength=phi.shape[1]) / N for c in C])        # N_s [D, S]
    joint = share[:, :, None] * phi
    joint /= joint.sum(axis=(1, 2), keepdims=True)
    ps, pw = joint.sum(axis=2, keepdims=True), joint.sum(axis=1, keepdims=True)
    with np.errstate(divide="ignore", invalid="ignore"):
        terms = np.where(joint > 0, joint * np.log(joint / (ps * pw)), 0.0)
    return float(np.mean(terms.sum(axis=(1, 2))))


def plugin_mutual_information(C, z, words) -> float:
    """``plug-in``: MI of the scenes' (C_n, w_{n z_n}) pairs per draw, averaged."""
    C, z, words = np.asarray(C), np.asarray(z), np.asarray(words)
    loc = words[np.arange(words.shape[0]), z]                                        # [D, N]
    return float(np.mean([mutual_info_score(c, w) for c, w in zip(C, loc)]))


def other_scores(fit, ids, vocabs) -> dict[str, list[float]]:
    """Per list, the ``types`` and ``plug-in`` scores from its draws."""
    out = {"types": [], "plug-in": []}
    for k, vocab in enumerate(vocabs):
        d = draws(fit, k)[0]
        real = np.array([not str(w).startswith("<pad:") for w in vocab])
        out["types"].append(type_mutual_information(d["C"], d["phi"], real))
        out["plug-in"].append(plugin_mutual_information(d["C"], d["z"], ids[k]))
    return out


def exact_count(words, true_words) -> int:
    return sum(w in words for w in true_words)


def run_cell(config: str, condition: str, method: str, n_candidates: int, trial: int):
    """Rerun one grid cell; returns (iteration records, final location words, true words)."""
    exp = load_experiment(config)
    cfg, spec = exp.settings(condition)
    spec = EXPERIMENT1 if spec is None else spec
    base = exp.experiment.base_seed
    dseed, seed = data_seed(base, n_candidates, trial), trial_seed(base, method, n_candidates, trial)
    scenes = simulate(spec, n_candidates, dseed, exp.experiment.per_concept)
    true_words = [c.word for c in spec.concepts]
    records = []

    def on_lists(g, fit, ids, vocabs, scores, k):
        words = list_words(fit, vocabs, cfg.estimate.partition)
        records.append({"iteration": g, "scores": [float(x) for x in scores], "selected": k, "words": words,
                        "exact": [exact_count(w, true_words) for w in words], **other_scores(fit, ids, vocabs)})

    result = run_algorithm1(scenes, cfg, method, seed=seed, data_seed=dseed, on_lists=on_lists)
    return records, list(result.final.metrics["location_words"]), true_words


def _iteration_md(rec, n_true: int) -> list[str]:
    order = np.argsort(rec["scores"])[::-1]
    lines = [f"### Iteration {rec['iteration']} (selected: list {rec['selected']})", "",
             "| list | I^R eq. (16) | types | plug-in | exact (of %d) | location words |" % n_true,
             "|---|---|---|---|---|---|"]
    for k in order:
        mark = " **selected**" if k == rec["selected"] else ""
        lines.append(f"| {k}{mark} | {rec['scores'][k]:.3f} | {rec['types'][k]:.3f} | {rec['plug-in'][k]:.3f} | "
                     f"{rec['exact'][k]} | {' '.join(rec['words'][k])} |")
    return lines + [""]


def summary_rows(records, n_true: int) -> list[str]:
    """Per iteration: the exact count of the list eq. (16) selects (and of the lists the other
    scores would pick), the best exact count among the lists, how many lists reach all true
    words, and how far eq. (16) puts the selected list above the best of those."""
    lines = ["| iteration | exact: eq. (16) (selected) | exact: types | exact: plug-in | best exact | "
             "lists with all exact | I^R selected - best-exact list's |", "|---|---|---|---|---|---|---|"]
    for rec in records:
        ex, sc = np.asarray(rec["exact"]), np.asarray(rec["scores"])
        best = int(ex.max())
        top = int(np.argmax(np.where(ex == best, sc, -np.inf)))
        alt = [int(ex[int(np.argmax(rec[name]))]) for name in ("types", "plug-in")]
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


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("config")
    ap.add_argument("--condition", default="")
    ap.add_argument("--method", default="rescam")
    ap.add_argument("--candidates", type=int, default=3)
    ap.add_argument("--trial", type=int, default=0)
    ap.add_argument("--out", type=Path, default=None)
    args = ap.parse_args(argv)
    records, final_words, true_words = run_cell(args.config, args.condition, args.method, args.candidates,
                                                args.trial)
    page = write_page(args, records, final_words, true_words)
    out = args.out or OUT_DIR / (f"{Path(args.config).stem}_{args.condition or 'main'}_{args.method}_"
                                 f"j{args.candidates}_t{args.trial}.md")
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(page)
    out.with_suffix(".json").write_text(json.dumps({"config": args.config, "condition": args.condition,
                                                    "method": args.method, "candidates": args.candidates,
                                                    "trial": args.trial, "true_words": true_words,
                                                    "final_words": final_words, "iterations": records}))
    print(page)


if __name__ == "__main__":
    main()
