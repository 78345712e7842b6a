"""The report of a grid with ``[[conditions]]`` (paper Appendix B, Fig. B1).

A conditions grid (e.g. ``configs/appendixB.toml``: distance means 1-10 m x two MH run lengths)
repeats methods x J x trials per named condition; each row carries its ``condition``, its
``distance_mean`` and the run length of concept learning (``num_warmup``, ``num_samples``).
:func:`write_conditions_report` writes ``report.md`` with

* mean ± sd (n) of ARI, PAR and reference accuracy per condition x method x J (``conditions.csv``);
* Fig. B1 (``figB1_ari.png``, ``figB1_par.png``, and ``figB1_reference.png`` for reference
  accuracy, which the paper does not plot): the mean (error bars = sd) against the distance
  mean, one line per setting (the run length, burn-in + iterations, and e of eq. (2) when the grid
  varies it), when the distance mean varies;
* the trend Appendix B describes, as numbers: per setting, the mean of each metric over the
  distances up to ``near`` (default 6 m) and beyond it;
* the settings compared on the same trials (:func:`paired_table`): a condition's seeds ignore the
  condition, so the rows of two settings at one distance with the same (trial, seed) saw the same
  scenes and lattices; per distance, and pooled over the distances up to ``near`` and beyond it,
  the mean difference of each metric from the baseline setting (the shortest run), how many pairs
  it rose / tied / fell in, and the two-sided Wilcoxon signed-rank p-value
  (``scipy.stats.wilcoxon``; '-' where every difference is zero);
* with a baseline condition (``experiment.baseline`` of the grid, or ``rescam report --baseline``),
  every other condition against it on the same trials (:func:`condition_pairs`): the same
  statistics, per method and J, for conditions that differ in anything (the list selection, a
  prior), not only in the run length;
* per condition, the fractions of trials with every location word exact and with the true number
  of concepts (:func:`conditions_fractions`, the columns of the Experiment I report's Table 10
  section), when the rows carry the learned words (e.g. ``configs/experiment1_per.toml``, which
  varies the recognizer's error rate instead of the distance).
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
from scipy.stats import wilcoxon  # noqa: E402

from rescam.evaluation.figures import save_figure  # noqa: E402
from rescam.evaluation.report import MAJOR_SHARE, _fmt, _md, learning_fractions, machines_summary  # noqa: E402  (imported lazily)

__all__ = ["has_conditions", "conditions_table", "conditions_fractions", "plot_fig_b1", "trend_table",
           "paired_table", "condition_pairs", "write_conditions_report"]

METRICS = {"ari": "ARI", "par": "PAR", "reference_accuracy": "reference accuracy"}
# Fig. B1 (A: ARI, B: PAR) and, beyond the paper, reference accuracy against the distance
FIG_B1 = {"ari": "figB1_ari.png", "par": "figB1_par.png", "reference_accuracy": "figB1_reference.png"}


def has_conditions(df: pd.DataFrame) -> bool:
    return "condition" in df and df["condition"].fillna("").ne("").any()


def _run_length(df: pd.DataFrame) -> pd.Series:
    """'burn-in 50 + 100' per row (from num_warmup / num_samples; '?' where a row lacks them)."""
    def label(rec) -> str:
        w, n = rec.get("num_warmup"), rec.get("num_samples")
        return "?" if pd.isna(w) or pd.isna(n) else f"burn-in {int(w)} + {int(n)}"
    return df.apply(label, axis=1)


def _setting(df: pd.DataFrame, run_length: pd.Series) -> pd.Series:
    """The line of Fig. B1 a row belongs to: its run length, plus e of eq. (2)
    (``distractor_max_distance``) when the grid has several e at one distance. An e that changes
    only with the distance (``configs/appendixB_distractors.toml``) stays out of the label, so the
    distances still form one line. Rows written before rows carried e read 'e = ?' only in a grid
    where e varies; otherwise e is left out of the label."""
    e = df["distractor_max_distance"] if "distractor_max_distance" in df else pd.Series(None, index=df.index)
    per_distance = e.fillna(-1.0).groupby(df["distance_mean"]).nunique() if "distance_mean" in df else None
    if e.dropna().nunique() <= 1 or (per_distance is not None and per_distance.max() <= 1):
        return run_length
    return run_length + e.map(lambda v: ", e = ?" if pd.isna(v) else f", e = {v:g} m")


def conditions_table(df: pd.DataFrame) -> pd.DataFrame:
    """Per condition x method x J: distance mean, run length, setting (the run length, plus e of eq.
    (2) when the grid varies it), trials, and mean / sd / n per metric."""
    length = _run_length(df)
    df = df.assign(run_length=length, setting=_setting(df, length))
    records = []
    keys = ["condition", "method", "n_candidates"]
    for (cond, method, j), g in df.groupby(keys, sort=False):
        rec = {"condition": cond, "method": method, "J": int(j), "distance_mean": g["distance_mean"].iloc[0],
               "run_length": g["run_length"].iloc[0], "setting": g["setting"].iloc[0], "trials": len(g)}
        for metric in METRICS:
            v = pd.to_numeric(g[metric], errors="coerce").dropna()
            rec.update({f"{metric}_mean": v.mean(), f"{metric}_sd": v.std(), f"{metric}_n": len(v)})
        records.append(rec)
    return pd.DataFrame(records).sort_values(["method", "J", "setting", "distance_mean"], kind="stable",
                                             ignore_index=True)


def plot_fig_b1(table: pd.DataFrame, metric: str, path) -> Path:
    """Fig. B1: mean ``metric`` (error bars = sd) against the distance mean, a line per setting
    (run length, and e when it varies; and per method / J when there are several)."""
    fig, ax = plt.subplots(figsize=(6, 3.6))
    for (method, j, length), g in table.groupby(["method", "J", "setting"], sort=False):
        g = g.sort_values("distance_mean")
        several = table[["method", "J"]].drop_duplicates().shape[0] > 1
        label = f"{method}, J={j}, {length}" if several else length
        ax.errorbar(g["distance_mean"], g[f"{metric}_mean"], yerr=g[f"{metric}_sd"].fillna(0), marker="o",
                    capsize=3, label=label)
    ax.set_xlabel("mean distance to the reference object (m)")
    ax.set_ylabel(METRICS[metric])
    ax.set_ylim(min(0.0, float(table[f"{metric}_mean"].min()) - 0.05), 1.05)
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    return save_figure(fig, path)


def trend_table(table: pd.DataFrame, near: float = 6.0) -> pd.DataFrame:
    """Per method, J and setting (run length, and e when it varies): mean of each metric's condition
    means over distances <= ``near`` and > ``near`` (Appendix B: 'almost the same up to six,
    deteriorated beyond')."""
    records = []
    for (method, j, length), g in table.groupby(["method", "J", "setting"], sort=False):
        rec = {"method": method, "J": j, "setting": length}
        for metric in METRICS:
            col = g[f"{metric}_mean"]
            rec[f"{metric} d<={near:g}"] = col[g["distance_mean"] <= near].mean()
            rec[f"{metric} d>{near:g}"] = col[g["distance_mean"] > near].mean()
        records.append(rec)
    return pd.DataFrame(records)


def _baseline_order(df: pd.DataFrame) -> list[str]:
    """The settings, shortest run first (then smallest e of eq. (2), then by name): the first is
    the baseline of :func:`paired_table`."""
    zero = pd.Series(0, index=df.index)
    key = pd.DataFrame({"setting": df["setting"],
                        "length": pd.to_numeric(df.get("num_warmup", zero), errors="coerce").fillna(0)
                        + pd.to_numeric(df.get("num_samples", zero), errors="coerce").fillna(0),
                        "e": pd.to_numeric(df["distractor_max_distance"], errors="coerce").fillna(-1.0)
                        if "distractor_max_distance" in df else 0.0})
    first = key.groupby("setting").min().reset_index()
    return list(first.sort_values(["length", "e", "setting"])["setting"])


def _paired_record(a: pd.DataFrame, b: pd.DataFrame, metric: str) -> dict:
    """Mean of ``b - a`` over the pairs, rises / ties / falls, and the Wilcoxon p-value."""
    diff = (pd.to_numeric(b[metric], errors="coerce") - pd.to_numeric(a[metric], errors="coerce")).dropna()
    rounded = diff.round(9)          # a tie is a tie, not a float's last digit
    p = np.nan
    if (rounded != 0).any():
        p = float(wilcoxon(rounded, zero_method="zsplit").pvalue)
    return {f"{metric} diff": diff.mean() if len(diff) else np.nan,
            f"{metric} up/tie/down": f"{int((rounded > 0).sum())}/{int((rounded == 0).sum())}/{int((rounded < 0).sum())}",
            f"{metric} p": p}


def _aligned(base: pd.DataFrame, other: pd.DataFrame, key: list[str]) -> tuple[pd.DataFrame, pd.DataFrame]:
    """The rows of ``base`` and of ``other`` that share ``key``, in the same order (the pairs)."""
    b, o = base.set_index(key), other.set_index(key)
    common = b.index.intersection(o.index)
    return b.loc[common].reset_index(), o.loc[common].reset_index()


def paired_table(df: pd.DataFrame, near: float = 6.0) -> pd.DataFrame | None:
    """Each setting against the baseline (the shortest run) on the same trials (module docstring):
    per method, J and distance, and pooled over distances <= ``near`` and > ``near``; None when the
    grid has one setting or no distance, or when a setting does not name one condition per distance
    (conditions that differ in something else, e.g. the recognizer's PER, would pair ambiguously).
    Rows pair on (method, J, distance, trial, seed)."""
    if "distance_mean" not in df or "trial" not in df:
        return None
    length = _run_length(df)
    df = df.assign(setting=_setting(df, length))
    order = _baseline_order(df)
    if len(order) < 2:
        return None
    key = ["method", "n_candidates", "distance_mean", "trial", "seed"]
    if df.duplicated(["setting", *key]).any():
        return None
    base = df[df["setting"] == order[0]]
    records = []
    for setting in order[1:]:
        a, b = _aligned(base, df[df["setting"] == setting], key)
        groups = [(f"{d:g}", a["distance_mean"] == d) for d in sorted(a["distance_mean"].unique())]
        groups += [(f"<= {near:g}", a["distance_mean"] <= near), (f"> {near:g}", a["distance_mean"] > near)]
        for (method, j), in_cell in a.groupby(["method", "n_candidates"]).groups.items():
            cell = a.index.isin(in_cell)
            for label, mask in groups:
                sel = cell & mask.to_numpy()
                if not sel.any():
                    continue
                rec = {"method": method, "J": int(j), "setting": setting, "baseline": order[0],
                       "distance": label, "pairs": int(sel.sum())}
                for metric in METRICS:
                    rec.update(_paired_record(a[sel], b[sel], metric))
                records.append(rec)
    return pd.DataFrame(records)


def condition_pairs(df: pd.DataFrame, baseline: str) -> pd.DataFrame:
    """Every other condition against the condition ``baseline``, per method and J, on the rows
    with the same (method, J, trial, seed): pairs, and per metric the mean difference (condition -
    baseline), rises / ties / falls and the Wilcoxon p (:func:`_paired_record`). A condition's
    seeds ignore the condition, so a pair saw the same scenes and lattices. Raises ValueError when
    no row is of condition ``baseline``."""
    cond = df["condition"].fillna("") if "condition" in df else pd.Series("", index=df.index)
    if not (cond == baseline).any():
        have = ", ".join(repr(c) for c in pd.unique(cond) if c) or "none"
        raise ValueError(f"baseline condition {baseline!r}: no rows of that condition (conditions: {have})")
    key = ["method", "n_candidates", "trial", "seed"]
    records = []
    for name in (c for c in pd.unique(cond) if c != baseline):
        a, b = _aligned(df[cond == baseline], df[cond == name], key)
        for (method, j), rows in a.groupby(["method", "n_candidates"]).groups.items():
            sel = a.index.isin(rows)
            rec = {"condition": name, "baseline": baseline, "method": method, "J": int(j), "pairs": int(sel.sum())}
            for metric in METRICS:
                rec.update(_paired_record(a[sel], b[sel], metric))
            records.append(rec)
    return pd.DataFrame(records)


def _condition_pairs_md(pairs: pd.DataFrame) -> list[str]:
    return [f"\n## Conditions paired with the baseline condition {pairs['baseline'].iloc[0]!r} on the same trials "
            "(also condition_pairs.csv)\n",
            "Pairs: rows of the condition and of the baseline with the same (method, J, trial, seed), which saw "
            f"the same scenes and lattices. {_pairs_legend('condition')}\n",
            _md(pairs.drop(columns="baseline"))]


def _pairs_legend(what: str) -> str:
    """What the columns of :func:`_paired_record` mean, for the rows compared (``what``)."""
    return (f"diff: mean of ({what} - baseline) over the pairs; up/tie/down: pairs in which the {what} scored "
            "higher / the same / lower; p: two-sided Wilcoxon signed-rank test of the differences (zero "
            "differences split, '-' where all are zero), not corrected for the number of rows.")


#: Row fields :func:`~rescam.evaluation.report.learning_fractions` reads.
_WORD_FIELDS = ("location_words", "true_concepts", "concept_sizes", "n_concepts")


def conditions_fractions(df: pd.DataFrame) -> pd.DataFrame | None:
    """Per condition x method x J, :func:`~rescam.evaluation.report.learning_fractions` (every true
    word exact, fragments, true / major concept count, mean concepts); None when the rows lack the
    learned words."""
    if not all(f in df for f in _WORD_FIELDS):
        return None
    parts = []
    for cond, g in df.groupby("condition", sort=True):
        part = learning_fractions(g.dropna(subset=list(_WORD_FIELDS)))
        part.insert(0, "condition", cond)
        parts.append(part)
    return pd.concat(parts, ignore_index=True)


def _summary_md(table: pd.DataFrame) -> str:
    show = table[["condition", "method", "J", "distance_mean", "setting", "trials"]].copy()
    for metric, name in METRICS.items():
        show[name] = [("-" if n == 0 else f"{m:.3f} ± {_fmt(s)} (n={n})") for m, s, n in
                      zip(table[f"{metric}_mean"], table[f"{metric}_sd"], table[f"{metric}_n"])]
    return _md(show)


def write_conditions_report(directory: Path, df: pd.DataFrame, out: Path, near: float = 6.0,
                            baseline: str | None = None) -> Path:
    """``report.md``, ``conditions.csv``, ``fractions.csv`` and Fig. B1 of a conditions grid
    (module docstring); with ``baseline`` (a condition with rows) also ``condition_pairs.csv``.
    Creates ``out``; a ``baseline`` without rows fails before anything is written."""
    pairs = None if baseline is None else condition_pairs(df, baseline)
    out.mkdir(parents=True, exist_ok=True)
    for stale in ("paired.csv", "condition_pairs.csv"):     # an earlier report's, which this one may not write
        (out / stale).unlink(missing_ok=True)
    table = conditions_table(df)
    table.to_csv(out / "conditions.csv", index=False)
    sections = [f"# Conditions report: {directory}\n",
                f"- source: `{directory / 'trials.jsonl'}`; {len(df)} rows; {table['condition'].nunique()} "
                f"conditions; methods {', '.join(sorted(df['method'].unique()))}",
                f"- computed on: {machines_summary(df)}\n",
                "## Summary (mean ± sd (n) per condition, method and J; also conditions.csv)\n",
                _summary_md(table)]
    fractions = conditions_fractions(df)
    if fractions is not None:
        fractions.to_csv(out / "fractions.csv", index=False)
        sections += ["## Learned words and concepts per condition (also fractions.csv)\n",
                     "Fractions of trials: every true word learned exactly; number of concepts = number "
                     f"of true concepts (major: only concepts holding at least {MAJOR_SHARE:.0%} of the scenes).\n",
                     _md(fractions.rename(columns={"n_candidates": "J"}))]
    if table["distance_mean"].nunique() > 1:
        sections.append("## Fig. B1: scores against the mean distance to the reference object\n")
        for metric, name in FIG_B1.items():
            plot_fig_b1(table, metric, out / name)
            sections.append(f"- {METRICS[metric]}: ![{METRICS[metric]}]({name})")
        sections.append(f"\n## Trend (mean of the condition means, distances <= {near:g} m and beyond)\n")
        sections.append(_md(trend_table(table, near)))
    paired = paired_table(df, near)
    if paired is not None and not paired.empty:
        paired.to_csv(out / "paired.csv", index=False)
        sections += [f"\n## Settings paired on the same trials (each against {paired['baseline'].iloc[0]}; "
                     "also paired.csv)\n",
                     "A condition's seeds ignore the condition, so two settings' rows with the same trial saw the "
                     f"same scenes and lattices. {_pairs_legend('setting')}\n",
                     _md(paired.drop(columns="baseline"))]
    if pairs is not None and not pairs.empty:
        pairs.to_csv(out / "condition_pairs.csv", index=False)
        sections += _condition_pairs_md(pairs)
    path = out / "report.md"
    path.write_text("\n".join(sections) + "\n")
    return path
