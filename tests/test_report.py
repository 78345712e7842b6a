"""`rescam report`: statistics of a synthetic grid equal pandas / scipy on the same groups, the
orderings and Table 10 fractions of constructed cases, valid PNGs linked from report.md, and
one-line errors with exit code 2."""

import json
import re

import numpy as np
import pandas as pd
import pytest
from scipy.stats import tukey_hsd
from typer.testing import CliRunner

from rescam.cli import app
from rescam.evaluation import report as rp
from rescam.trial import ROW_KEYS

TRUE = [{"word": w, "mean_angle_deg": a, "kappa": 14.0}
        for w, a in (("mae", 0.0), ("ushiro", 90.0), ("migi", 180.0), ("hidari", 270.0))]
WORDS = [c["word"] for c in TRUE]
MEANS = {"baseline": 0.3, "mi": 0.4, "clm": 0.5, "rescam": 0.6, "truewords": 0.8}
JS, TRIALS = (3, 5), 6
PNG = b"\x89PNG\r\n\x1a\n"
runner = CliRunner()


def make_row(method, j, trial, ari, par, ref, words=WORDS, mi_curve=(1.0, 1.5, 1.7)):
    """A full trial row (keys ROW_KEYS) with the given metrics and learned words."""
    s = len(words)
    row = {"method": method, "n_candidates": j, "trial": trial, "seed": 1, "data_seed": 2, "ari": ari, "par": par,
           "reference_accuracy": ref, "n_concepts": s, "location_words": list(words),
           "par_by_word": {w: (1.0 if w in words else 0.5) for w in WORDS}, "mu": 1.02, "sd_distance": 0.21,
           "mean_angles_deg": [90.0 * i for i in range(s)], "kappa": [12.0] * s, "concept_sizes": [19] * s,
           "true_concepts": TRUE, "distance_mean": 1.0, "distance_sd": 0.2, "num_warmup": 50, "num_samples": 100,
           "distractor_max_distance": 5.0,
           "mutual_information": [] if method == "truewords" else list(mi_curve),
           "iteration_words": [], "object_words": None, "object_par": None, "object_par_by_word": None,
           "learned_object_words": None, "seconds": 2.0 + trial, "phase_seconds": {},
           "machine": {"cpu": "test CPU", "vector": ["avx2"], "cores": 2}}
    assert set(row) == set(ROW_KEYS)
    return row


def synthetic_rows(seed=0):
    """5 methods x J in (3, 5) x 6 trials, metrics = method mean - 0.05 (J - 3) + noise; rescam at J=3
    misses 'migi' (learns 'gi') in trials 4 and 5; baseline J=3 trial 2 has PAR None."""
    rng = np.random.default_rng(seed)
    rows = []
    for method, mean in MEANS.items():
        for j in JS:
            for t in range(TRIALS):
                ari, par, ref = mean - 0.05 * (j - 3) + rng.normal(0, 0.05, 3)
                words = ["mae", "ushiro", "gi", "hidari"] if (method, j) == ("rescam", 3) and t >= 4 else WORDS
                rows.append(make_row(method, j, t, float(ari), None if (method, j, t) == ("baseline", 3, 2) else
                                     float(par), float(ref), words, mi_curve=rng.normal(1.5, 0.1, 4).tolist()))
    return rows


def write_grid(path, rows, truncated=True, stale=None):
    """trials.jsonl of ``rows`` (after the ``stale`` rows, which later rows of the same key replace),
    optionally ending in a truncated line."""
    path.mkdir(parents=True, exist_ok=True)
    lines = [json.dumps(r) for r in (stale or []) + rows]
    (path / "trials.jsonl").write_text("\n".join(lines) + ("\n" + lines[0][:40] if truncated else "\n"))
    return path


@pytest.fixture(scope="module")
def grid(tmp_path_factory):
    rows = synthetic_rows()
    stale = [make_row("baseline", 3, 0, -0.9, 0.1, 0.1)]
    return write_grid(tmp_path_factory.mktemp("grid"), rows, stale=stale), rows


@pytest.fixture(scope="module")
def df(grid):
    return rp.load_rows(grid[0])


@pytest.fixture(scope="module")
def report(grid):
    return rp.write_report(grid[0])


def test_load_rows_drops_truncated_line_and_keeps_last_duplicate(grid, df):
    rows = grid[1]
    assert len(df) == len(rows) == 5 * 2 * TRIALS
    assert df.attrs["skipped_lines"] == [len(rows) + 2]
    first = df[(df.method == "baseline") & (df.n_candidates == 3) & (df.trial == 0)]
    assert first["ari"].item() == rows[0]["ari"]
    assert list(dict.fromkeys(df.method)) == list(MEANS)
    assert np.isnan(df[(df.method == "baseline") & (df.n_candidates == 3) & (df.trial == 2)]["par"].item())


def test_summary_matches_pandas_by_hand(grid, df):
    expected = pd.DataFrame(grid[1]).astype({"par": float}).groupby(["method", "n_candidates"])
    summary = rp.summary_table(df).set_index(["method", "n_candidates"])
    for metric in rp.METRICS:
        for key, values in expected[metric]:
            values = values.dropna()
            assert summary.loc[key, f"{metric}_mean"] == pytest.approx(values.mean(), abs=1e-12)
            assert summary.loc[key, f"{metric}_sd"] == pytest.approx(values.std(ddof=1), abs=1e-12)
            assert summary.loc[key, f"{metric}_n"] == len(values)
    assert summary.loc[("baseline", 3), "par_n"] == TRIALS - 1
    assert summary.loc[("rescam", 3), "label"] == "CLM+MI (ReSCAM)"


@pytest.mark.parametrize("metric", list(rp.METRICS))
def test_tukey_p_values_equal_scipy(grid, df, metric):
    table = rp.tukey_tables(df, metric)
    for j in JS:
        groups = [[r[metric] for r in grid[1] if r["method"] == m and r["n_candidates"] == j
                   and r[metric] is not None] for m in MEANS]
        res = tukey_hsd(*groups)
        ci = res.confidence_interval(0.95)
        got = table[table.n_candidates == j]
        assert len(got) == 10
        for rec in got.itertuples():
            a, b = list(MEANS).index(rec.method_a), list(MEANS).index(rec.method_b)
            assert a < b
            assert rec.p_value == pytest.approx(res.pvalue[a, b], rel=1e-12)
            assert rec.mean_diff == pytest.approx(res.statistic[a, b], rel=1e-12)
            assert (rec.ci_low, rec.ci_high) == pytest.approx((ci.low[a, b], ci.high[a, b]), rel=1e-12)


def test_tukey_skips_methods_and_js_without_two_values():
    rows = [make_row("rescam", 3, t, 0.5 + 0.1 * t, 0.5, 0.5) for t in range(3)]
    rows += [make_row("clm", 3, 0, 0.2, 0.5, 0.5), make_row("mi", 5, 0, 0.3, 0.5, 0.5)]
    rows += [make_row("mi", 3, t, 0.1 * t, 0.5, 0.5) for t in range(2)]
    table = rp.tukey_tables(pd.DataFrame(rows), "ari")
    assert list(zip(table.n_candidates, table.method_a, table.method_b)) == [(3, "mi", "rescam")]


def _means_df(means):
    """Two trials per method at J=3 with the given mean ARI/PAR/reference accuracy (values m +- 0.01)."""
    return pd.DataFrame([make_row(m, 3, t, v + d, v + d, v + d)
                         for m, v in means.items() for t, d in enumerate((-0.01, 0.01))])


def test_orderings_hold_and_fail():
    held = rp.ordering_checks(_means_df(MEANS))
    assert held[list(rp.ORDERINGS)].to_numpy().all()
    failed = rp.ordering_checks(_means_df({"baseline": 0.5, "mi": 0.4, "clm": 0.6, "rescam": 0.55, "truewords": 0.58}))
    assert not failed[list(rp.ORDERINGS)].to_numpy().any()
    partial = rp.ordering_checks(_means_df({"mi": 0.4, "rescam": 0.6}))
    assert partial[list(rp.ORDERINGS)].isna().all().all()


def test_table10_fractions(df):
    fractions = rp.learning_fractions(df).set_index(["method", "n_candidates"])
    assert fractions.loc[("rescam", 3), "all_words_exact"] == pytest.approx(4 / 6)
    assert fractions.loc[("rescam", 5), "all_words_exact"] == 1.0
    # 'gi' is a proper part of 'migi': one of four words in two of six trials
    assert fractions.loc[("rescam", 3), "fragments"] == pytest.approx(2 * 0.25 / 6)
    assert fractions.loc[("rescam", 5), "fragments"] == 0.0
    assert (fractions["true_concept_count"] == 1.0).all()
    # one small extra concept: counted by true_concept_count, not by major_concept_count (5 %)
    extra = df.copy()
    extra["concept_sizes"] = [[19, 19, 19, 16, 3]] * len(df)
    extra["n_concepts"] = 5
    fr = rp.learning_fractions(extra)
    assert (fr["true_concept_count"] == 0.0).all() and (fr["major_concept_count"] == 1.0).all()
    extra["concept_sizes"] = [[19, 19, 19, 15, 4]] * len(df)    # 4 of 76 scenes is over 5 %
    assert (rp.learning_fractions(extra)["major_concept_count"] == 0.0).all()
    matches = rp.word_matches(df).set_index(["method", "n_candidates", "word"])
    assert matches.loc[("rescam", 3, "migi"), "exact"] == pytest.approx(4 / 6)
    assert matches.loc[("rescam", 3, "migi"), "best"] == "migi"
    assert matches.loc[("rescam", 3, "migi"), "par"] == pytest.approx((4 * 1.0 + 2 * 0.5) / 6)
    table = rp.best_matches(rp.pick_trial(df, "rescam:3:4")).set_index("correct")
    assert table.loc["migi", "estimated"] == "gi" and table.loc["migi", "accuracy"] == pytest.approx(0.5)
    assert table.loc["mae", ["english", "estimated", "accuracy"]].tolist() == ["front", "mae", 1.0]


def test_pick_trial_default_and_errors(df):
    row = rp.pick_trial(df)
    assert (row["method"], row["n_candidates"], row["trial"]) == ("rescam", 3, 0)
    assert rp.pick_trial(df, "MI:5:2")["method"] == "mi"
    for bad in ("rescam:3", "rescam:x:0", "rescam:4:0"):
        with pytest.raises(ValueError, match="--trial"):
            rp.pick_trial(df, bad)


def test_estimate_from_row_round_trips_words(df):
    row = rp.pick_trial(df, "rescam:3:4")
    est = rp.estimate_from_row(row)
    assert est.location_words == ("mae", "ushiro", "gi", "hidari")
    assert est.lam == pytest.approx(1 / 0.21 ** 2) and est.nu[1] == pytest.approx(np.pi / 2)


def test_report_files_and_links(report):
    out = report.parent
    text = report.read_text()
    links = re.findall(r"\]\(([^)]+)\)", text)
    assert {"fig9a_ari.png", "fig9b_par.png", "fig9c_reference_accuracy.png", "fig8_distributions.png",
            "mutual_information.png"} <= set(links)
    for link in links:
        assert (out / link).read_bytes()[:8] == PNG
    for section in ("## Summary", "## Orderings", "## Tukey", "## Table 10", "## Compute time", "missing cells: none"):
        assert section in text
    n_rows = len(rp.load_rows(out.parent))
    assert f"- computed on: test CPU (avx2), 2 cores: {n_rows} rows" in text
    assert len(pd.read_csv(out / "summary.csv")) == 10
    assert len(pd.read_csv(out / "tukey.csv")) == 3 * 2 * 10
    assert "skipped malformed lines of trials.jsonl: 62" in text


def test_partial_grid_names_missing_cells(tmp_path):
    rows = [r for r in synthetic_rows() if not (r["method"] == "mi" and r["n_candidates"] == 5 and r["trial"] >= 3)]
    rows = [r for r in rows if not (r["method"] == "truewords" and r["n_candidates"] == 5)]
    grid = write_grid(tmp_path / "g", rows, truncated=False)
    text = rp.write_report(grid, tmp_path / "out").read_text()
    assert "missing: MI, J = 5, trials [3, 4, 5]" in text
    assert "missing: TRUEWORDS, J = 5, trials [0, 1, 2, 3, 4, 5]" in text
    assert "no table.csv yet" in text
    # a stopped run also writes table.csv: with cells missing the report must not call it finished
    (grid / "table.csv").write_text("method\n")
    text = rp.write_report(grid, tmp_path / "out").read_text()
    assert "grid finished" not in text and "table.csv present, but cells are missing" in text


def test_missing_cells_against_experiment_toml_with_failures(tmp_path):
    rows = [r for r in synthetic_rows() if not (r["method"] == "clm" and r["n_candidates"] == 3 and r["trial"] == 1)]
    grid = write_grid(tmp_path / "g", rows)
    (grid / "experiment.toml").write_text('[experiment]\nname = "t"\nmethods = ["clm", "rescam"]\n'
                                          'candidates = [3, 7]\ntrials = 2\n')
    (grid / "failures.jsonl").write_text(json.dumps({"method": "clm", "n_candidates": 3, "trial": 1, "error": "x"})
                                         + "\n")
    assert rp.planned_grid(grid) == (["clm", "rescam"], [3, 7], [0, 1])
    missing = rp.missing_cells(rp.load_rows(grid), rp.planned_grid(grid))
    assert missing.values.tolist() == [["clm", 3, [1]], ["clm", 7, [0, 1]], ["rescam", 7, [0, 1]]]
    text = rp.write_report(grid).read_text()
    assert "missing: CLM, J = 3, trials [1] (failed, see failures.jsonl: [1])" in text
    assert "expected grid: experiment.toml" in text


def test_cli_report(grid, tmp_path):
    res = runner.invoke(app, ["report", str(grid[0]), "--out", str(tmp_path / "r"), "--trial", "clm:5:1"])
    assert res.exit_code == 0, res.output
    assert res.output.strip() == str(tmp_path / "r" / "report.md")
    assert "CLM, J = 5, trial 1" in (tmp_path / "r" / "report.md").read_text()


@pytest.mark.parametrize("case", ["empty", "missing", "no_rows", "bad_trial"])
def test_cli_errors_exit_2(grid, tmp_path, case):
    (tmp_path / "d").mkdir()
    if case == "no_rows":
        (tmp_path / "d" / "trials.jsonl").write_text('{"method": "res')
    target = {"empty": tmp_path / "d", "missing": tmp_path / "nope", "no_rows": tmp_path / "d",
              "bad_trial": grid[0]}[case]
    extra = ["--trial", "rescam:9:0"] if case == "bad_trial" else []
    res = runner.invoke(app, ["report", str(target), "--out", str(tmp_path / "r"), *extra])
    assert res.exit_code == 2
    lines = res.output.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ")
    assert not (tmp_path / "r").exists()
