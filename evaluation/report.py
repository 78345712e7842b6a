"""The report of an experiment grid (paper Sec. 5.3: Figs. 8-9, Table 10, Tukey's tests).

A results directory ``DIR`` of the grid runner holds ``trials.jsonl``: one trial row
(:data:`rescam.trial.ROW_KEYS`) per line, appended as trials finish.  :func:`write_report` reads
it (never ``table.csv``, which only exists once the grid is done) and writes to ``DIR/report``:

* ``report.md``: summary table (mean +- sd and n of ARI, PAR, reference accuracy per method x J),
  the orderings the paper reports (ReSCAM >= CLM >= Baseline, MI >= Baseline, TRUEWORDS highest),
  Tukey's HSD per metric and J, the figures, Table 10 and the word-learning fractions, compute time,
  and what is missing from the grid (the grid of ``experiment.toml`` when present, failed trials of
  ``failures.jsonl`` named);
* ``summary.csv`` (:func:`summary_table`) and ``tukey.csv`` (:func:`tukey_tables`, all metrics);
* PNGs: Fig. 9 A-C (``fig9a_ari.png``, ``fig9b_par.png``, ``fig9c_reference_accuracy.png``),
  Fig. 8 for one trial (``fig8_distributions.png``) and the max I^R per iteration of Algorithm 1
  (``mutual_information.png``).

Methods are ordered and labelled as in Table 9 (:data:`rescam.inference.iterative.METHODS`).
"""

from __future__ import annotations

import json
import tomllib
from collections import Counter
from itertools import combinations
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
from matplotlib.ticker import MaxNLocator  # noqa: E402
from scipy.stats import tukey_hsd  # noqa: E402

from rescam.evaluation.figures import plot_distributions, save_figure  # noqa: E402
from rescam.evaluation.metrics import TrueConcept  # noqa: E402
from rescam.inference.estimate import PointEstimate  # noqa: E402
from rescam.inference.iterative import METHODS  # noqa: E402
from rescam.lexicon.phonemes import phoneme_accuracy  # noqa: E402
from rescam.machine import machine_label  # noqa: E402
from rescam.trial import ROW_KEYS  # noqa: E402

__all__ = ["METRICS", "ORDERINGS", "load_rows", "method_label", "summary_table", "tukey_tables",
           "ordering_checks", "planned_grid", "failed_cells", "missing_cells", "timing_table", "pick_trial",
           "estimate_from_row", "true_concepts_from_row", "best_matches", "word_matches", "learning_fractions",
           "plot_metric_bars", "plot_trial_distributions", "plot_mutual_information", "write_report"]

#: The metrics of Fig. 9 A-C, with their names in the report.
METRICS = {"ari": "ARI", "par": "PAR", "reference_accuracy": "reference accuracy"}
#: The orderings of Sec. 5.3 that :func:`ordering_checks` tests, in mean, per metric and J.
ORDERINGS = ("ReSCAM >= CLM >= Baseline", "MI >= Baseline", "TRUEWORDS highest")
_KEY = ["method", "n_candidates", "trial"]
_FIG9 = {"ari": "fig9a_ari.png", "par": "fig9b_par.png", "reference_accuracy": "fig9c_reference_accuracy.png"}
_ENGLISH = {"mae": "front", "ushiro": "back", "migi": "right", "hidari": "left"}   # Table 10
_COLORS = {m: plt.get_cmap("tab10")(i) for i, m in enumerate(METHODS)}


# --------------------------------------------------------------------------- rows


def load_rows(directory) -> pd.DataFrame:
    """The trial rows of ``directory/trials.jsonl`` as a DataFrame, one row per (method, J, trial).

    Blank lines are ignored; a line that is not a JSON object with ``method``, ``n_candidates`` and
    ``trial`` (e.g. the truncated last line of an interrupted run) is skipped and its number kept in
    ``df.attrs["skipped_lines"]``.  Of repeated (method, J, trial) the last row wins.  Columns of
    :data:`~rescam.trial.ROW_KEYS` absent from every row are added as None; the metrics are floats
    (NaN where None).  Rows are sorted by Table 9 method order, J and trial.  An existing directory
    without rows gives an empty DataFrame; a missing directory or file raises FileNotFoundError.
    """
    path = Path(directory) / "trials.jsonl"
    if not Path(directory).is_dir():
        raise FileNotFoundError(f"{directory}: no such results directory")
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such file (not a grid results directory?)")
    rows, skipped = [], []
    for number, line in enumerate(path.read_text().splitlines(), start=1):
        row = _parse(line)
        if row is None and line.strip():
            skipped.append(number)
        elif row is not None:
            rows.append(row)
    df = pd.DataFrame(rows)
    df = df.reindex(columns=list(dict.fromkeys([*ROW_KEYS, *df.columns])))
    key = _KEY
    if "condition" in df:                       # a grid with [[conditions]]: one row per condition too
        df["condition"] = df["condition"].fillna("")
        key = ["condition", *_KEY]
    df = df.drop_duplicates(subset=key, keep="last").astype({"n_candidates": int, "trial": int})
    for metric in METRICS:
        df[metric] = pd.to_numeric(df[metric], errors="coerce").astype(float)
    df = _sorted(df)
    df.attrs["skipped_lines"] = skipped
    return df


def _parse(line: str) -> dict | None:
    """One JSON row, or None for a blank line, malformed JSON or an object without the key columns."""
    try:
        row = json.loads(line)
    except json.JSONDecodeError:
        return None
    return row if isinstance(row, dict) and all(k in row for k in _KEY) else None


def _method_rank(method: str) -> int:
    """Position in Table 9; methods it does not list come after, in name order."""
    return list(METHODS).index(method) if method in METHODS else len(METHODS)


def _sorted(df: pd.DataFrame) -> pd.DataFrame:
    """Rows by (Table 9 order, method name, J, trial), index reset."""
    if df.empty:
        return df.reset_index(drop=True)
    rank = df["method"].map(_method_rank)
    order = np.lexsort((df["trial"], df["n_candidates"], df["method"], rank))
    return df.iloc[order].reset_index(drop=True)


def method_label(method: str) -> str:
    """The Table 9 label of a method name (``rescam`` -> ``CLM+MI (ReSCAM)``); unknown names as is."""
    return METHODS[method].label if method in METHODS else method


def _methods(df: pd.DataFrame) -> list[str]:
    """The methods present, in Table 9 order."""
    return sorted(df["method"].unique(), key=lambda m: (_method_rank(m), m))


def _js(df: pd.DataFrame) -> list[int]:
    """The J values present, ascending."""
    return sorted(int(j) for j in df["n_candidates"].unique())


def _values(group: pd.DataFrame, metric: str) -> pd.Series:
    """The non-missing values of ``metric`` in ``group``."""
    return group[metric].dropna()


# --------------------------------------------------------------------------- statistics


def summary_table(df: pd.DataFrame) -> pd.DataFrame:
    """Per method x J: ``trials`` and, per metric M of :data:`METRICS`, ``M_mean``, ``M_sd``
    (sample sd, ddof=1; NaN for fewer than 2 values) and ``M_n`` (values that are not None).

    Columns ``method``, ``label`` (Table 9), ``n_candidates``, ``trials``, then the metric columns;
    rows in Table 9 order, then J.
    """
    records = []
    for (method, j), group in df.groupby(["method", "n_candidates"], sort=False):
        rec = {"method": method, "label": method_label(method), "n_candidates": int(j), "trials": len(group)}
        for metric in METRICS:
            values = _values(group, metric)
            rec.update({f"{metric}_mean": values.mean(), f"{metric}_sd": values.std(), f"{metric}_n": len(values)})
        records.append(rec)
    return pd.DataFrame(records)


def tukey_tables(df: pd.DataFrame, metric: str) -> pd.DataFrame:
    """Tukey's HSD of ``metric`` across methods, per J (:func:`scipy.stats.tukey_hsd`).

    A method enters the test of a J when it has >= 2 values there (None/NaN dropped); a J with fewer
    than 2 such methods is left out.  One row per method pair (a, b), a before b in Table 9 order:
    ``metric``, ``n_candidates``, ``method_a``, ``method_b``, ``label_a``, ``label_b``, ``n_a``,
    ``n_b``, ``mean_diff`` (mean a - mean b), ``p_value``, ``ci_low``, ``ci_high`` (95 %).
    """
    records = []
    for j in _js(df):
        cell = df[df["n_candidates"] == j]
        groups = {m: v for m in _methods(cell) if len(v := _values(cell[cell["method"] == m], metric)) >= 2}
        if len(groups) < 2:
            continue
        res = tukey_hsd(*groups.values())
        ci = res.confidence_interval(0.95)
        names = list(groups)
        for a, b in combinations(range(len(names)), 2):
            records.append({
                "metric": metric, "n_candidates": j, "method_a": names[a], "method_b": names[b],
                "label_a": method_label(names[a]), "label_b": method_label(names[b]),
                "n_a": len(groups[names[a]]), "n_b": len(groups[names[b]]),
                "mean_diff": float(res.statistic[a, b]), "p_value": float(res.pvalue[a, b]),
                "ci_low": float(ci.low[a, b]), "ci_high": float(ci.high[a, b])})
    return pd.DataFrame(records, columns=["metric", "n_candidates", "method_a", "method_b", "label_a", "label_b",
                                          "n_a", "n_b", "mean_diff", "p_value", "ci_low", "ci_high"])


def _chain(means: dict, names: tuple[str, ...]) -> bool | None:
    """Whether ``means[names[0]] >= means[names[1]] >= ...``; None when one of them has no mean."""
    if any(pd.isna(means.get(n)) for n in names):
        return None
    return all(means[a] >= means[b] for a, b in zip(names, names[1:]))


def _highest(means: dict, name: str) -> bool | None:
    """Whether ``means[name]`` is >= every other mean; None without it or without any other."""
    others = [v for m, v in means.items() if m != name and not pd.isna(v)]
    if pd.isna(means.get(name)) or not others:
        return None
    return bool(means[name] >= max(others))


def ordering_checks(df: pd.DataFrame) -> pd.DataFrame:
    """Per metric x J, whether each ordering of :data:`ORDERINGS` holds in mean.

    Columns ``metric``, ``n_candidates`` and one per ordering: True, False, or None when a method
    it names has no value at that J.
    """
    summary = summary_table(df)
    records = []
    for metric in METRICS:
        for j in _js(df):
            cell = summary[summary["n_candidates"] == j]
            means = dict(zip(cell["method"], cell[f"{metric}_mean"]))
            records.append({"metric": metric, "n_candidates": j,
                            ORDERINGS[0]: _chain(means, ("rescam", "clm", "baseline")),
                            ORDERINGS[1]: _chain(means, ("mi", "baseline")),
                            ORDERINGS[2]: _highest(means, "truewords")})
    return pd.DataFrame(records, columns=["metric", "n_candidates", *ORDERINGS])


def _orderings_md(orderings: pd.DataFrame) -> list[str]:
    """The Sec. 5.3 orderings section, or nothing when no ordering can be checked on these methods
    (Experiment II's ReSCAM and ReSCAM+O: every cell would be '-')."""
    if not orderings[list(ORDERINGS)].notna().any(axis=None):
        return []
    return ["## Orderings of Sec. 5.3 (in mean; '-' = a method is missing)\n",
            _md(orderings.rename(columns={"n_candidates": "J"}))]


def planned_grid(directory) -> tuple[list[str], list[int], list[int]] | None:
    """(methods, J values, trial indices) of ``directory/experiment.toml`` (its ``[experiment]``
    ``methods``, ``candidates``, ``trials`` from ``first_trial``), or None when the file is absent
    or lacks them."""
    path = Path(directory) / "experiment.toml"
    try:
        exp = tomllib.loads(path.read_text())["experiment"]
        first = int(exp.get("first_trial", 0))
        return (list(exp["methods"]), [int(j) for j in exp["candidates"]],
                list(range(first, first + int(exp["trials"]))))
    except (OSError, tomllib.TOMLDecodeError, KeyError, TypeError, ValueError):
        return None


def failed_cells(directory) -> set[tuple[str, int, int]]:
    """The (method, J, trial) of every parseable line of ``directory/failures.jsonl`` (empty without it)."""
    path = Path(directory) / "failures.jsonl"
    lines = path.read_text().splitlines() if path.is_file() else []
    return {(r["method"], int(r["n_candidates"]), int(r["trial"])) for r in map(_parse, lines) if r is not None}


def missing_cells(df: pd.DataFrame, grid: tuple[list[str], list[int], list[int]] | None = None) -> pd.DataFrame:
    """The (method, J) cells lacking some trial of ``grid`` = (methods, J values, trial indices),
    by default the full grid the rows imply (every method x J x trial index seen): columns
    ``method``, ``n_candidates``, ``missing`` (sorted trial indices); empty for a complete grid."""
    methods, js, trials = grid or (_methods(df), _js(df), sorted(int(t) for t in df["trial"].unique()))
    records = []
    for method in methods:
        for j in js:
            have = set(df.loc[(df["method"] == method) & (df["n_candidates"] == j), "trial"].astype(int))
            if gone := [t for t in trials if t not in have]:
                records.append({"method": method, "n_candidates": j, "missing": gone})
    return pd.DataFrame(records, columns=["method", "n_candidates", "missing"])


def timing_table(df: pd.DataFrame) -> pd.DataFrame:
    """Per method: ``trials``, ``mean_seconds`` per trial and ``total_seconds`` (the rows' ``seconds``)."""
    seconds = pd.to_numeric(df["seconds"], errors="coerce")
    grouped = seconds.groupby(df["method"], sort=False)
    return pd.DataFrame({"method": list(grouped.groups), "trials": grouped.size().values,
                         "mean_seconds": grouped.mean().values, "total_seconds": grouped.sum().values})


# --------------------------------------------------------------------------- one trial, Table 10


def pick_trial(df: pd.DataFrame, spec: str | None = None) -> pd.Series:
    """The row of ``spec`` = ``METHOD:J:TRIAL`` (method by name, e.g. ``rescam:3:0``).

    Without ``spec``: the ReSCAM+O row (else the ReSCAM row) at the smallest J with the lowest
    trial index, or, without either, the same for the first method present in Table 9 order.  A malformed or absent
    ``spec`` raises ValueError.
    """
    if spec is None:
        present = set(df["method"])
        method = next((m for m in ("rescam+o", "rescam") if m in present), None) or _methods(df)[0]
        return df[df["method"] == method].sort_values(["n_candidates", "trial"]).iloc[0]
    parts = spec.split(":")
    if len(parts) != 3 or not parts[1].strip().isdigit() or not parts[2].strip().isdigit():
        raise ValueError(f"--trial: expected METHOD:J:TRIAL (e.g. rescam:3:0), got {spec!r}")
    method, j, trial = parts[0].strip().lower(), int(parts[1]), int(parts[2])
    hit = df[(df["method"] == method) & (df["n_candidates"] == j) & (df["trial"] == trial)]
    if hit.empty:
        raise ValueError(f"--trial: no row for method {method!r}, J={j}, trial {trial} in trials.jsonl")
    return hit.iloc[0]


def estimate_from_row(row) -> PointEstimate:
    """The estimated distributions of a row as a :class:`PointEstimate` for plotting.

    weights = ``concept_sizes``, mu, lam = 1/``sd_distance``^2, nu = ``mean_angles_deg`` in rad,
    kappa, and a one-hot phi over vocab = ``location_words`` so that ``location_words`` round-trips.
    The row has no partition, reference indices or psi: they are empty / uniform (like
    :func:`rescam.evaluation.metrics.oracle_estimate`).
    """
    words = tuple(row["location_words"])
    return PointEstimate(
        partition=np.zeros(0, int), reference=np.zeros(0, int),
        weights=np.asarray(row["concept_sizes"], float), mu=float(row["mu"]),
        lam=float(row["sd_distance"]) ** -2, nu=np.deg2rad(np.asarray(row["mean_angles_deg"], float)),
        kappa=np.asarray(row["kappa"], float), phi=np.eye(len(words)),
        psi=np.full(len(words), 1.0 / max(len(words), 1)), vocab=words)


def true_concepts_from_row(row) -> list[TrueConcept]:
    """The true concepts of a row (``true_concepts`` with the row's distance mean and sd)."""
    return [TrueConcept(c["word"], float(np.deg2rad(c["mean_angle_deg"])), float(c["kappa"]),
                        row["distance_mean"], row["distance_sd"]) for c in row["true_concepts"]]


def _best_match(word: str, location_words) -> tuple[str | None, float]:
    """The learned word closest to ``word`` by phoneme accuracy (``word`` itself when learned) and
    that accuracy; (None, NaN) without learned words."""
    if word in location_words:
        return word, 1.0
    if not location_words:
        return None, float("nan")
    scores = [phoneme_accuracy(w, word) for w in location_words]
    best = int(np.argmax(scores))
    return location_words[best], scores[best]


def best_matches(row) -> pd.DataFrame:
    """Table 10 for one row: per true word ``english``, ``correct``, ``estimated`` (the learned
    location word of highest phoneme accuracy against it), ``accuracy`` (that phoneme accuracy)
    and ``par`` (the row's ``par_by_word`` of the true word, NaN when absent)."""
    par = row["par_by_word"] or {}
    records = []
    for concept in row["true_concepts"]:
        word = concept["word"]
        est, acc = _best_match(word, list(row["location_words"]))
        records.append({"english": _ENGLISH.get(word, ""), "correct": word, "estimated": est,
                        "accuracy": acc, "par": par.get(word, float("nan"))})
    return pd.DataFrame(records, columns=["english", "correct", "estimated", "accuracy", "par"])


def word_matches(df: pd.DataFrame) -> pd.DataFrame:
    """Table 10 over trials: per method x J x true word, ``best`` (the most common best-matching
    learned word; of tied ones the true word), ``best_share`` (its fraction of the trials),
    ``exact`` (fraction of trials with a learned word equal to the true word) and ``par`` (mean
    ``par_by_word``)."""
    records = []
    for (method, j), group in df.groupby(["method", "n_candidates"], sort=False):
        tables = [best_matches(row) for _, row in group.iterrows()]
        for word, rows in pd.concat(tables).groupby("correct", sort=False):
            counts = Counter(rows["estimated"].dropna())
            best = max(counts, key=lambda w: (counts[w], w == word), default=None)
            records.append({"method": method, "n_candidates": int(j), "word": word, "best": best,
                            "best_share": counts[best] / len(rows), "exact": float(np.mean(rows["estimated"] == word)),
                            "par": rows["par"].mean()})
    return pd.DataFrame(records, columns=["method", "n_candidates", "word", "best", "best_share", "exact", "par"])


def _all_exact(row) -> bool:
    """Whether every true word of the row is among its learned location words."""
    return all(c["word"] in row["location_words"] for c in row["true_concepts"])


def _fragment_share(row) -> float:
    """Share of the row's true words that were not learned but a proper part of them was (a learned
    location word that is a substring of the true word: 'dari' or 'hi' for 'hidari')."""
    learned = [w for w in row["location_words"] if w]
    words = [c["word"] for c in row["true_concepts"]]
    return float(np.mean([w not in learned and any(v in w for v in learned) for w in words]))


#: Share of the scenes a concept must hold to count in ``major_concept_count``: small extra
#: concepts of a few scenes (carrier fragments, misrecognitions) are common, and this says whether
#: the rest of the partition has the true number of concepts.
MAJOR_SHARE = 0.05


def _major_concepts(row) -> int:
    sizes = np.asarray(row["concept_sizes"], float)
    return int(np.sum(sizes >= MAJOR_SHARE * sizes.sum()))


def learning_fractions(df: pd.DataFrame) -> pd.DataFrame:
    """Per method x J: ``trials``, ``all_words_exact`` (fraction of trials in which every true word
    is a learned location word), ``fragments`` (mean share of true words learned only as a proper
    part of the word, see :func:`_fragment_share`), ``true_concept_count`` (fraction with
    ``n_concepts`` equal to the number of true concepts), ``major_concept_count`` (the same with
    only the concepts holding at least :data:`MAJOR_SHARE` of the scenes counted) and
    ``mean_concepts``."""
    records = []
    for (method, j), group in df.groupby(["method", "n_candidates"], sort=False):
        rows = [row for _, row in group.iterrows()]
        records.append({"method": method, "n_candidates": int(j), "trials": len(rows),
                        "all_words_exact": float(np.mean([_all_exact(r) for r in rows])),
                        "fragments": float(np.mean([_fragment_share(r) for r in rows])),
                        "true_concept_count": float(np.mean([r["n_concepts"] == len(r["true_concepts"])
                                                             for r in rows])),
                        "major_concept_count": float(np.mean([_major_concepts(r) == len(r["true_concepts"])
                                                              for r in rows])),
                        "mean_concepts": float(np.mean([r["n_concepts"] for r in rows]))})
    return pd.DataFrame(records)


# --------------------------------------------------------------------------- figures


def plot_metric_bars(summary: pd.DataFrame, metric: str, path) -> Path:
    """Fig. 9 A-C: mean ``metric`` per J (x axis), one bar per method, error bars = sd."""
    js, methods = sorted(summary["n_candidates"].unique()), _methods(summary)
    width = 0.8 / len(methods)
    fig, ax = plt.subplots(figsize=(2.0 + 1.3 * len(js), 4.0))
    for i, method in enumerate(methods):
        cell = summary[summary["method"] == method].set_index("n_candidates").reindex(js)
        x = np.arange(len(js)) + (i - (len(methods) - 1) / 2) * width
        ax.bar(x, cell[f"{metric}_mean"], width, yerr=cell[f"{metric}_sd"].fillna(0.0), capsize=3,
               label=method_label(method), color=_COLORS.get(method, "0.5"))
    ax.set_xticks(np.arange(len(js)), [str(j) for j in js])
    ax.set_xlabel("number of candidate reference objects J")
    ax.set_ylabel(METRICS[metric])
    ax.set_title(f"({'ABC'[list(METRICS).index(metric)]}) {METRICS[metric]}")
    ax.axhline(0.0, color="black", lw=0.6)
    ax.grid(axis="y", alpha=0.3)
    ax.legend(fontsize=7, loc="best")
    return save_figure(fig, path)


def plot_trial_distributions(row, path, seed: int = 0) -> Path:
    """Fig. 8 for one row: (A) the true concepts, (B) the estimated ones, as sample clouds in the
    reference frame (:func:`rescam.evaluation.figures.plot_distributions`)."""
    return plot_distributions(true_concepts_from_row(row), estimate_from_row(row), path, seed=seed,
                              distance_mean=row["distance_mean"], distance_sd=row["distance_sd"])


def _has_iterations(value) -> bool:
    return isinstance(value, list) and len(value) > 0


def plot_mutual_information(df: pd.DataFrame, path) -> Path | None:
    """Max I^R of eq. (16) per iteration of Algorithm 1, mean +- sd over trials, one line per method
    with iterations, one panel per J; None (nothing written) when no row has iterations."""
    rows = df[df["mutual_information"].map(_has_iterations)]
    if rows.empty:
        return None
    js = _js(rows)
    fig, axes = plt.subplots(1, len(js), figsize=(4.4 * len(js), 3.6), squeeze=False)
    for ax, j in zip(axes[0], js):
        cell = rows[rows["n_candidates"] == j]
        for method in _methods(cell):
            curves = pd.DataFrame(cell.loc[cell["method"] == method, "mutual_information"].tolist())
            mean, sd = curves.mean().to_numpy(), curves.std().fillna(0.0).to_numpy()
            it = np.arange(1, len(mean) + 1)
            color = _COLORS.get(method, "0.5")
            ax.plot(it, mean, marker="o", ms=3, color=color, label=method_label(method))
            ax.fill_between(it, mean - sd, mean + sd, color=color, alpha=0.2)
        ax.set_title(f"J = {j}")
        ax.xaxis.set_major_locator(MaxNLocator(integer=True))
        ax.set_xlabel("iteration of Algorithm 1")
        ax.set_ylabel("max I^R over the lists")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    return save_figure(fig, path)


# --------------------------------------------------------------------------- report.md


def _fmt(x, digits: int = 3) -> str:
    """A number for a table: '-' for missing, ints as is, floats with ``digits`` decimals."""
    if x is None or (isinstance(x, float) and np.isnan(x)):
        return "-"
    if isinstance(x, (bool, np.bool_)):
        return "yes" if x else "no"
    if isinstance(x, (int, np.integer)):
        return str(x)
    if isinstance(x, (float, np.floating)):
        return f"{x:.{digits}g}" if abs(x) < 1e-3 and x != 0 else f"{x:.{digits}f}"
    return str(x)


def _md(table: pd.DataFrame) -> str:
    """A DataFrame as a Markdown table (cells through :func:`_fmt`)."""
    if table.empty:
        return "(none)\n"
    lines = ["| " + " | ".join(map(str, table.columns)) + " |", "|" + "---|" * len(table.columns)]
    lines += ["| " + " | ".join(_fmt(v) for v in row) + " |" for row in table.itertuples(index=False)]
    return "\n".join(lines) + "\n"


def _mean_sd(rec, metric: str) -> str:
    """'mean ± sd (n)' of one summary record."""
    mean, sd, n = rec[f"{metric}_mean"], rec[f"{metric}_sd"], rec[f"{metric}_n"]
    return "-" if n == 0 else f"{mean:.3f} ± {_fmt(sd)} (n={n})"


def _summary_md(summary: pd.DataFrame) -> str:
    table = pd.DataFrame({"method": summary["label"], "J": summary["n_candidates"], "trials": summary["trials"],
                          **{name: [_mean_sd(r, m) for _, r in summary.iterrows()] for m, name in METRICS.items()}})
    return _md(table)


def _tukey_md(df: pd.DataFrame, tukey: pd.DataFrame) -> str:
    """Per metric and J, the Tukey pairs (p < 0.05 marked), or why a J has no test."""
    parts = []
    for metric, name in METRICS.items():
        parts.append(f"### {name}\n")
        for j in _js(df):
            pairs = tukey[(tukey["metric"] == metric) & (tukey["n_candidates"] == j)]
            if pairs.empty:
                parts.append(f"J = {j}: no test (fewer than 2 methods with >= 2 values).\n")
                continue
            table = pd.DataFrame({"A": pairs["label_a"], "B": pairs["label_b"], "mean A - B": pairs["mean_diff"],
                                  "p": pairs["p_value"], "95% CI": [f"[{lo:.3f}, {hi:.3f}]" for lo, hi in
                                                                     zip(pairs["ci_low"], pairs["ci_high"])],
                                  "p < 0.05": pairs["p_value"] < 0.05})
            parts.append(f"J = {j}:\n\n{_md(table)}")
    return "\n".join(parts)


def _words_md(df: pd.DataFrame) -> str:
    """Aggregated Table 10: per method x J, for each true word 'best (exact %, PAR)'."""
    matches = word_matches(df)
    cells = {}
    for rec in matches.itertuples(index=False):
        key = (method_label(rec.method), rec.n_candidates)
        cells.setdefault(key, {})[rec.word] = f"{rec.best or '-'} (exact {rec.exact:.0%}, PAR {_fmt(rec.par)})"
    table = pd.DataFrame([{"method": m, "J": j, **words} for (m, j), words in cells.items()])
    return _md(table.fillna("-"))


def _figures(df: pd.DataFrame, summary: pd.DataFrame, row, out: Path) -> list[str]:
    """Write the PNGs; return the Markdown lines that link (or explain the absence of) each."""
    lines = []
    for metric, name in METRICS.items():
        if summary[f"{metric}_n"].sum() == 0:
            lines.append(f"- Fig. 9 {name}: no values in any row.")
            continue
        plot_metric_bars(summary, metric, out / _FIG9[metric])
        lines.append(f"- Fig. 9 {name} (mean, error bars = sd): ![{name}]({_FIG9[metric]})")
    plot_trial_distributions(row, out / "fig8_distributions.png")
    lines.append(f"- Fig. 8, true (A) vs estimated (B) distributions of {method_label(row['method'])}, "
                 f"J = {row['n_candidates']}, trial {row['trial']}: ![Fig. 8](fig8_distributions.png)")
    if plot_mutual_information(df, out / "mutual_information.png") is None:
        lines.append("- Max I^R per iteration: no row has iterations of Algorithm 1.")
    else:
        lines.append("- Max I^R per iteration of Algorithm 1 (mean ± sd over trials): "
                     "![max I^R](mutual_information.png)")
    return lines


def _grid_md(directory: Path, df: pd.DataFrame) -> str:
    """Rows count, J values, trials, skipped lines, missing grid cells (against experiment.toml when
    present; failed trials of failures.jsonl named) and missing metric values."""
    grid = planned_grid(directory)
    missing, failed = missing_cells(df, grid), failed_cells(directory)
    if not (directory / "table.csv").is_file():
        status = "no table.csv yet"
    elif missing.empty:
        status = "grid finished (table.csv present)"
    else:       # table.csv is written whenever a run ends, also a stopped one
        status = "table.csv present, but cells are missing (below): rerun `rescam experiment` to resume"
    lines = [f"- source: `{directory / 'trials.jsonl'}`; {len(df)} rows; {status}",
             f"- methods: {', '.join(method_label(m) for m in _methods(df))}; J: {', '.join(map(str, _js(df)))}; "
             f"trial indices: {df['trial'].min()}..{df['trial'].max()}",
             f"- expected grid: {'experiment.toml' if grid else 'every method x J x trial index seen'}"]
    if skipped := df.attrs.get("skipped_lines"):
        lines.append(f"- skipped malformed lines of trials.jsonl: {', '.join(map(str, skipped))}")
    lines.append(f"- computed on: {machines_summary(df)}")
    if missing.empty:
        lines.append("- missing cells: none (every method x J has every trial)")
    for rec in missing.itertuples(index=False):
        fails = [t for t in rec.missing if (rec.method, rec.n_candidates, t) in failed]
        lines.append(f"- missing: {method_label(rec.method)}, J = {rec.n_candidates}, trials {rec.missing}"
                     + (f" (failed, see failures.jsonl: {fails})" if fails else ""))
    for metric, name in METRICS.items():
        if gone := int(df[metric].isna().sum()):
            lines.append(f"- {name} missing (None) in {gone} of {len(df)} rows")
    return "\n".join(lines) + "\n"


def machines_summary(df: pd.DataFrame) -> str:
    """Which machines computed the rows (the rows' ``machine``, :func:`rescam.machine.machine_label`)
    and how many rows each, commonest first: rows from different CPUs or installs may differ in
    float32 rounding and, through it, in a trial's path (docs/experiments.md, "Seeds")."""
    labels = [machine_label(m) for m in df["machine"]] if "machine" in df else ["not recorded"] * len(df)
    counts = pd.Series(labels, dtype=object).value_counts(sort=True)
    return "; ".join(f"{label}: {n} row{'' if n == 1 else 's'}" for label, n in counts.items()) or "no rows"


def _timing_md(df: pd.DataFrame) -> str:
    timing = timing_table(df)
    table = pd.DataFrame({"method": timing["method"].map(method_label), "trials": timing["trials"],
                          "mean seconds per trial": timing["mean_seconds"], "total seconds": timing["total_seconds"]})
    return _md(table) + f"\nTotal compute: {timing['total_seconds'].sum():.1f} s.\n"


def _experiment2_sections(df: pd.DataFrame, out: Path) -> list[str]:
    """Section 6.2 (ReSCAM vs ReSCAM+O), when the rows have ReSCAM+O trials."""
    from rescam.evaluation import experiment2 as e2

    if not e2.has_objects(df):
        return []
    tests = e2.t_tests(df)
    tests.to_csv(out / "ttests.csv", index=False)
    shown = tests.assign(metric=tests["metric"].map(METRICS)).rename(columns={"n_candidates": "J"})
    return ["## Experiment II: Student's t-tests, ReSCAM+O vs ReSCAM per J (also ttests.csv)\n", _md(shown),
            "Claims of Sec. 6.2, in mean (p from the t-tests):\n", _md(e2.claims(tests, df)),
            "## Table 12: object words of ReSCAM+O (eq. 25) over trials\n", _md(e2.object_word_table(df)),
            "Trials with every location word exact and mean object-word PAR >= 0.85:\n", _md(e2.object_success(df))]


def _stored_baseline(directory: Path, df: pd.DataFrame) -> str | None:
    """``experiment.baseline`` of the grid's ``experiment.toml``, if the rows hold that condition
    yet (a grid whose baseline has not run still gets the rest of its report)."""
    path = directory / "experiment.toml"
    if not path.exists():
        return None
    name = tomllib.loads(path.read_text()).get("experiment", {}).get("baseline")
    return name if name is not None and (df["condition"].fillna("") == name).any() else None


def write_report(directory, out=None, trial: str | None = None, baseline: str | None = None) -> Path:
    """Write the report of results directory ``directory`` to ``out`` (default ``directory/report``).

    ``trial`` (``METHOD:J:TRIAL``) picks the row of Fig. 8 and Table 10 (default: :func:`pick_trial`).
    ``baseline`` names the condition a conditions grid's other conditions are paired with
    (default: the grid's ``experiment.baseline``, once that condition has rows).
    Writes ``report.md``, ``summary.csv``, ``tukey.csv`` and the PNGs; returns the path of
    ``report.md``.  Raises FileNotFoundError for a missing directory or ``trials.jsonl`` and
    ValueError for no rows or a bad ``trial``, before writing anything.
    """
    from rescam.evaluation.sensitivity import has_conditions, write_conditions_report

    directory = Path(directory)
    df = load_rows(directory)
    if df.empty:
        raise ValueError(f"{directory / 'trials.jsonl'}: no trial rows")
    out = directory / "report" if out is None else Path(out)
    if has_conditions(df):                      # e.g. Appendix B: Fig. B1 instead of Figs. 8-9
        baseline = _stored_baseline(directory, df) if baseline is None else baseline
        return write_conditions_report(directory, df, out, baseline=baseline)
    if baseline is not None:
        raise ValueError(f"baseline {baseline!r}: {directory / 'trials.jsonl'} has no [[conditions]] rows to pair")
    row = pick_trial(df, trial)
    out.mkdir(parents=True, exist_ok=True)
    summary = summary_table(df)
    tukey = pd.concat([tukey_tables(df, m) for m in METRICS], ignore_index=True)
    summary.to_csv(out / "summary.csv", index=False)
    tukey.to_csv(out / "tukey.csv", index=False)
    orderings = ordering_checks(df)
    orderings.insert(0, "metric name", orderings.pop("metric").map(METRICS))
    fractions = learning_fractions(df)
    fractions.insert(0, "label", fractions.pop("method").map(method_label))
    sections = [
        f"# Experiment report: {directory}\n", "## Grid\n", _grid_md(directory, df),
        "## Summary (mean ± sd (n) per method and J; also summary.csv)\n", _summary_md(summary),
        "## Figures\n", "\n".join(_figures(df, summary, row, out)) + "\n",
        *_orderings_md(orderings),
        "## Tukey's HSD per metric and J (also tukey.csv)\n", _tukey_md(df, tukey),
        f"## Table 10: learned words of {method_label(row['method'])}, J = {row['n_candidates']}, "
        f"trial {row['trial']}\n", _md(best_matches(row)),
        "Fractions of trials: every true word learned exactly; number of concepts = number of true concepts "
        f"(major: counting only concepts with at least {MAJOR_SHARE:.0%} of the scenes).\n",
        _md(fractions.rename(columns={"n_candidates": "J"})),
        "Per true word over trials: most common best-matching learned word (fraction of trials with "
        "the exact word, mean PAR of the word).\n", _words_md(df),
        *_experiment2_sections(df, out),
        "## Compute time\n", _timing_md(df),
    ]
    path = out / "report.md"
    path.write_text("\n".join(sections))
    return path
