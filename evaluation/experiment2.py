"""The Experiment II part of a grid report (paper section 6.2: Student's t-tests, Table 12).

When a results directory has ReSCAM+O rows, :func:`rescam.evaluation.report.write_report` adds:

* Student's t-test (:func:`scipy.stats.ttest_ind`, equal variances, two-sided) of ReSCAM+O against
  ReSCAM per J for ARI, PAR and reference accuracy (:func:`t_tests`, ``ttests.csv``); the paper
  reports these instead of Tukey's HSD for its two methods;
* the paper's claims as checks in mean: ReSCAM+O's ARI above ReSCAM's at J >= 5, its PAR at J >= 10,
  and how much each method's reference accuracy falls from the smallest to the largest J;
* Table 12 over trials (:func:`object_word_table`): per true object word, the most common word of
  eq. (25), the fraction of trials that learned it exactly, and its mean PAR; and per J the
  fraction of trials whose location words are all exact with mean object PAR >= 0.85.

Figs. 11 A-C are the report's bar figures (``fig9*.png``) of these two methods; Fig. 10 is the
distribution figure of the ReSCAM+O trial the report picks.
"""

from __future__ import annotations

from collections import Counter

import numpy as np
import pandas as pd
from scipy.stats import ttest_ind

__all__ = ["t_tests", "claims", "object_word_table", "object_success", "has_objects"]

A, B = "rescam", "rescam+o"
METRICS = {"ari": "ARI", "par": "PAR", "reference_accuracy": "reference accuracy"}


def has_objects(df: pd.DataFrame) -> bool:
    return B in set(df["method"])


def t_tests(df: pd.DataFrame) -> pd.DataFrame:
    """Per J and metric with >= 2 values of both methods: means, mean difference (ReSCAM+O -
    ReSCAM), t statistic, p-value and n of each."""
    records = []
    for j in sorted(df["n_candidates"].unique()):
        for metric in METRICS:
            a = df[(df["method"] == A) & (df["n_candidates"] == j)][metric].dropna()
            b = df[(df["method"] == B) & (df["n_candidates"] == j)][metric].dropna()
            if len(a) < 2 or len(b) < 2:
                continue
            res = ttest_ind(b, a, equal_var=True)
            records.append({"n_candidates": int(j), "metric": metric, "mean_rescam": a.mean(),
                            "mean_rescam_o": b.mean(), "diff": b.mean() - a.mean(), "t": float(res.statistic),
                            "p_value": float(res.pvalue), "n_rescam": len(a), "n_rescam_o": len(b)})
    return pd.DataFrame(records, columns=["n_candidates", "metric", "mean_rescam", "mean_rescam_o", "diff", "t",
                                          "p_value", "n_rescam", "n_rescam_o"])


def claims(tests: pd.DataFrame, df: pd.DataFrame) -> pd.DataFrame:
    """Section 6.2's claims, in mean, per J: ARI(ReSCAM+O) > ARI(ReSCAM) for J >= 5, PAR for J >= 10."""
    records = []
    for rec in tests.itertuples(index=False):
        if (rec.metric == "ari" and rec.n_candidates >= 5) or (rec.metric == "par" and rec.n_candidates >= 10):
            records.append({"claim": f"{METRICS[rec.metric]}: ReSCAM+O > ReSCAM", "J": rec.n_candidates,
                            "holds (mean)": bool(rec.diff > 0), "p": rec.p_value, "p < 0.05": rec.p_value < 0.05})
    js = sorted(df["n_candidates"].unique())
    for method in (A, B):
        ref = df[df["method"] == method].groupby("n_candidates")["reference_accuracy"].mean()
        if len(js) >= 2 and js[0] in ref and js[-1] in ref:
            # Not a yes/no claim: the paper says ReSCAM+O's falls "much less", so both means go in
            # the result column and the reader compares the two methods' rows.
            records.append({"claim": f"reference accuracy of {method} falls with J", "J": f"{js[0]} -> {js[-1]}",
                            "holds (mean)": f"{ref[js[0]]:.3f} -> {ref[js[-1]]:.3f} "
                                            f"({ref[js[-1]] - ref[js[0]]:+.3f})",
                            "p": None, "p < 0.05": None})
    return pd.DataFrame(records)


def object_word_table(df: pd.DataFrame) -> pd.DataFrame:
    """Table 12 over the ReSCAM+O trials per J: per true object word the most common learned word
    (eq. 25), the fraction of trials with it exact, and its mean PAR."""
    records = []
    rows = df[(df["method"] == B) & df["object_words"].notna()]
    for j, group in rows.groupby("n_candidates"):
        words = [w for ws in group["object_words"] for w in ws]
        for word in dict.fromkeys(words):
            learned = [ws[word] for ws in group["object_words"] if word in ws]
            pars = [p[word] for p in group["object_par_by_word"] if p and word in p]
            best = Counter(learned).most_common(1)[0][0]
            records.append({"J": int(j), "correct": word, "estimated (most common)": best,
                            "exact": float(np.mean([w == word for w in learned])), "PAR": float(np.mean(pars)),
                            "trials": len(learned)})
    return pd.DataFrame(records)


OBJECT_PAR_BAR = 0.85   # issue 5's bar: every location word exact and mean object PAR >= this


def meets_object_bar(location_words, true_words, object_par, threshold: float = OBJECT_PAR_BAR) -> bool:
    """Issue 5's bar for one estimate: every true location word among the learned ones, and mean
    object PAR (None: not scored) at least ``threshold``."""
    return all(w in location_words for w in true_words) and object_par is not None and object_par >= threshold


def object_success(df: pd.DataFrame, threshold: float = OBJECT_PAR_BAR) -> pd.DataFrame:
    """Per J: ReSCAM+O trials whose four location words are all learned exactly and whose mean
    object PAR is >= ``threshold`` (the first 'done when' of Experiment II; :func:`meets_object_bar`)."""
    records = []
    for j, group in df[df["method"] == B].groupby("n_candidates"):
        ok = [meets_object_bar(r["location_words"], [c["word"] for c in r["true_concepts"]], r["object_par"], threshold)
              for _, r in group.iterrows()]
        records.append({"J": int(j), "trials": len(ok), f"location exact and object PAR >= {threshold}": int(sum(ok)),
                        "mean object PAR": float(group["object_par"].astype(float).mean())})
    return pd.DataFrame(records)
