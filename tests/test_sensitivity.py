"""The report of a conditions grid (evaluation/sensitivity.py, Appendix B's Fig. B1).

Synthetic rows with a known trend: ARI is flat up to 6 m and falls beyond with the short run, and
falls less with the long run. The tables must give exactly the means of the rows, the trend table
the means over distances, and the report must link Fig. B1."""

import json

import numpy as np
import pandas as pd
import pytest

from rescam.evaluation.report import load_rows, write_report
from rescam.evaluation.sensitivity import conditions_table, trend_table


def _ari(d, long_run):
    return 0.9 if d <= 6 else 0.9 - (0.05 if long_run else 0.15) * (d - 6)


@pytest.fixture
def grid(tmp_path):
    rng = np.random.default_rng(0)
    rows = []
    for long_run, (w, n) in ((False, (50, 100)), (True, (500, 1000))):
        for d in range(1, 11):
            for t in range(3):
                rows.append({"condition": f"d{d:02d}_{'mh1000' if long_run else 'mh100'}", "method": "rescam",
                             "n_candidates": 3, "trial": t, "seed": t, "distance_mean": float(d),
                             "num_warmup": w, "num_samples": n,
                             "ari": _ari(d, long_run) + [-0.01, 0.0, 0.01][t],
                             "par": float(rng.uniform(0.8, 1.0)), "reference_accuracy": 0.9})
    (tmp_path / "trials.jsonl").write_text("\n".join(json.dumps(r) for r in rows) + "\n")
    return tmp_path


def test_conditions_table_and_trend(grid):
    df = load_rows(grid)
    assert len(df) == 60                     # rows of different conditions are not duplicates
    table = conditions_table(df)
    assert len(table) == 20 and set(table["run_length"]) == {"burn-in 50 + 100", "burn-in 500 + 1000"}
    far = table[(table["distance_mean"] == 9.0) & (table["run_length"] == "burn-in 50 + 100")].iloc[0]
    assert far["ari_mean"] == pytest.approx(_ari(9, False)) and far["ari_sd"] == pytest.approx(0.01)
    assert far["trials"] == 3
    assert (table["setting"] == table["run_length"]).all()   # e does not vary here: not in the label
    trend = trend_table(table).set_index("setting")
    assert trend.loc["burn-in 50 + 100", "ari d<=6"] == pytest.approx(0.9)
    assert trend.loc["burn-in 50 + 100", "ari d>6"] == pytest.approx(np.mean([_ari(d, False) for d in (7, 8, 9, 10)]))
    assert trend.loc["burn-in 500 + 1000", "ari d>6"] > trend.loc["burn-in 50 + 100", "ari d>6"]
    assert trend.loc["burn-in 50 + 100", "reference_accuracy d>6"] == pytest.approx(0.9)


def test_settings_split_by_distractor_bound_when_it_varies(tmp_path):
    """Rows that differ only in e of eq. (2) are separate lines of Fig. B1 (and of the trend); rows
    without the field (written before rows carried it) beside one e value are one line, and so is
    an e that changes only with the distance."""
    rows = []
    for e, shift in ((5.0, 0.0), (15.0, -0.2), (None, 0.0)):
        for d in (1, 8):
            row = {"condition": f"d{d:02d}_e{e}", "method": "truewords", "n_candidates": 3, "trial": 0, "seed": 0,
                   "distance_mean": float(d), "num_warmup": 50, "num_samples": 100, "ari": 0.9 + shift,
                   "par": 1.0, "reference_accuracy": 1.0}
            if e is not None:
                row["distractor_max_distance"] = e
            rows.append(row)
    varied = conditions_table(pd.DataFrame(rows))
    assert set(varied["setting"]) == {"burn-in 50 + 100, e = 5 m", "burn-in 50 + 100, e = 15 m",
                                      "burn-in 50 + 100, e = ?"}
    trend = trend_table(varied).set_index("setting")
    assert trend.loc["burn-in 50 + 100, e = 15 m", "ari d>6"] == pytest.approx(0.7)
    one = conditions_table(pd.DataFrame([r for r in rows if r.get("distractor_max_distance") != 15.0]))
    assert set(one["setting"]) == {"burn-in 50 + 100"}
    moving = [dict(r, distractor_max_distance=r["distance_mean"] + 4) for r in rows if "distractor_max_distance" in r
              and r["distractor_max_distance"] == 5.0]      # e = d + 4: one e per distance, one line
    assert set(conditions_table(pd.DataFrame(moving))["setting"]) == {"burn-in 50 + 100"}


def test_conditions_report_links_fig_b1(grid):
    path = write_report(grid)
    text = path.read_text()
    assert "Fig. B1" in text and "(figB1_ari.png)" in text and "(figB1_par.png)" in text
    assert "(figB1_reference.png)" in text
    assert f"- computed on: not recorded: {len(load_rows(grid))} rows" in text     # rows without ``machine``
    for name in ("figB1_ari.png", "figB1_par.png", "figB1_reference.png", "conditions.csv"):
        assert (path.parent / name).stat().st_size > 0
    assert len(pd.read_csv(path.parent / "conditions.csv")) == 20


def test_conditions_report_counts_exact_words_and_concepts_per_condition(tmp_path):
    """A grid that varies something other than the distance (here the recognizer's PER): per
    condition, the report gives the fraction of trials with every true word exact and with the
    true number of concepts, counted from the rows' learned words and concept sizes."""
    true = [{"word": w, "mean_angle_deg": a, "kappa": 14.0} for w, a in
            (("mae", 0.0), ("ushiro", 90.0), ("migi", 180.0), ("hidari", 270.0))]
    learned = {  # condition -> per trial: (location words, concept sizes)
        "per005": [(["mae", "ushiro", "migi", "hidari"], [19, 19, 19, 19]),
                   (["hidari", "migi", "ushiro", "mae"], [20, 19, 19, 18])],
        "per020": [(["mae", "ushiro", "migi", "dari"], [19, 19, 19, 19]),
                   (["mae", "ushiro", "migi", "hidari", "migi"], [19, 19, 17, 19, 2])],
    }
    rows = [{"condition": cond, "method": "rescam", "n_candidates": 3, "trial": t, "seed": t,
             "distance_mean": 1.0, "num_warmup": 50, "num_samples": 100, "ari": 0.9, "par": 0.9,
             "reference_accuracy": 0.9, "location_words": words, "concept_sizes": sizes,
             "n_concepts": len(sizes), "true_concepts": true}
            for cond, trials in learned.items() for t, (words, sizes) in enumerate(trials)]
    (tmp_path / "trials.jsonl").write_text("\n".join(json.dumps(r) for r in rows) + "\n")
    path = write_report(tmp_path)
    fractions = pd.read_csv(path.parent / "fractions.csv").set_index("condition")
    assert fractions.loc["per005", "all_words_exact"] == 1.0
    assert fractions.loc["per020", "all_words_exact"] == 0.5          # 'dari' is not 'hidari'
    assert fractions.loc["per020", "fragments"] == pytest.approx(0.125)  # 1 of 4 words, 1 of 2 trials
    assert fractions.loc["per005", "true_concept_count"] == 1.0
    assert fractions.loc["per020", "true_concept_count"] == 0.5       # the 2-scene extra 'migi'
    assert fractions.loc["per020", "major_concept_count"] == 1.0      # 2 of 95 scenes < 5 %
    text = path.read_text()
    assert "Learned words and concepts per condition" in text and "Fig. B1" not in text


def test_paired_table_pairs_settings_on_the_same_trials():
    """The long run scores exactly 0.05 more ARI than the short run on every trial beyond 6 m, and
    the same up to 6 m, while the trials differ among themselves by much more (0.1 per trial).
    Pairing by (trial, seed) must give diff 0.05 with every pair up, whatever the row order; pairing
    by row order (rows shuffled) would not. The p-value is scipy's Wilcoxon test of those diffs."""
    from scipy.stats import wilcoxon

    from rescam.evaluation.sensitivity import paired_table
    rows = []
    for long_run, (w, n) in ((False, (50, 100)), (True, (500, 1000))):
        for d in (2.0, 8.0):
            for t in range(6):
                base = 0.4 + 0.1 * t
                rows.append({"condition": f"d{d:g}_{n}", "method": "rescam", "n_candidates": 3, "trial": t,
                             "seed": 100 + t, "distance_mean": d, "num_warmup": w, "num_samples": n,
                             "ari": base + (0.05 if long_run and d > 6 else 0.0),
                             "par": base - (0.01 * (t + 1) if long_run else 0.0), "reference_accuracy": 1.0})
    df = pd.DataFrame(rows).sample(frac=1.0, random_state=3).reset_index(drop=True)
    table = paired_table(df).set_index("distance")
    assert list(table.index) == ["2", "8", "<= 6", "> 6"]
    assert set(table["baseline"]) == {"burn-in 50 + 100"} and set(table["setting"]) == {"burn-in 500 + 1000"}
    assert table.loc["8", "pairs"] == 6 and table.loc["> 6", "pairs"] == 6
    assert table.loc["8", "ari diff"] == pytest.approx(0.05)
    assert table.loc["8", "ari up/tie/down"] == "6/0/0"
    assert table.loc["2", "ari diff"] == pytest.approx(0.0) and table.loc["2", "ari up/tie/down"] == "0/6/0"
    assert np.isnan(table.loc["2", "ari p"])                     # all ties: no test
    assert table.loc["8", "ari p"] == pytest.approx(wilcoxon([0.05] * 6).pvalue)
    par_diffs = [-0.01 * (t + 1) for t in range(6)]
    assert table.loc["2", "par diff"] == pytest.approx(np.mean(par_diffs))
    assert table.loc["2", "par up/tie/down"] == "0/0/6"
    assert table.loc["2", "par p"] == pytest.approx(wilcoxon(par_diffs).pvalue)
    assert table.loc["<= 6", "reference_accuracy up/tie/down"] == "0/6/0"
    # a trial run under only one setting has no pair
    assert paired_table(df[~((df["trial"] == 5) & (df["num_samples"] == 1000))]).set_index("distance").loc[
        "8", "pairs"] == 5
    assert paired_table(df[df["num_samples"] == 100]) is None   # one setting: nothing to pair
    # two conditions of one setting at one distance (they differ in something else): no pairing
    other = df[df["num_samples"] == 100].assign(condition=lambda x: x["condition"] + "_per010")
    assert paired_table(pd.concat([df, other], ignore_index=True)) is None


def test_conditions_report_has_the_paired_section(grid):
    path = write_report(grid)
    assert "Settings paired on the same trials" in path.read_text()
    paired = pd.read_csv(path.parent / "paired.csv")
    far = paired[paired["distance"] == "> 6"].iloc[0]
    # beyond 6 m the fixture's short run falls 0.15 per m and its long run 0.05: diff 0.1 * (d - 6), mean over 7-10 m
    assert far["ari diff"] == pytest.approx(np.mean([0.1 * (d - 6) for d in (7, 8, 9, 10)]))


def _selection_rows():
    """Three conditions of one run length at one distance (the held-out design of
    configs/experiment1_heldout.toml): 'paper', 'plugin' = paper + 0.04 in ARI on every trial,
    'crp' = paper - 0.01 * trial in PAR. The trials differ among themselves by 0.1 each, so only
    pairing by (trial, seed) gives these differences exactly."""
    rows = []
    for name in ("paper", "plugin", "crp"):
        for t in range(5):
            base = 0.5 + 0.1 * t
            rows.append({"condition": name, "method": "rescam", "n_candidates": 3, "trial": 10 + t, "seed": 7 + t,
                         "distance_mean": 1.0, "num_warmup": 50, "num_samples": 100,
                         "ari": base + (0.04 if name == "plugin" else 0.0),
                         "par": base - (0.01 * t if name == "crp" else 0.0), "reference_accuracy": 0.9})
    return pd.DataFrame(rows).sample(frac=1.0, random_state=1).reset_index(drop=True)


def test_conditions_pair_with_a_named_baseline_condition():
    from scipy.stats import wilcoxon

    from rescam.evaluation.sensitivity import condition_pairs, paired_table
    df = _selection_rows()
    assert paired_table(df) is None            # one run length: the run-length pairing cannot tell them apart
    table = condition_pairs(df, "paper").set_index("condition")
    assert list(table.index) == list(pd.unique(df.loc[df["condition"] != "paper", "condition"]))
    assert (table["pairs"] == 5).all() and set(table["baseline"]) == {"paper"}
    assert table.loc["plugin", "ari diff"] == pytest.approx(0.04) and table.loc["plugin", "ari up/tie/down"] == "5/0/0"
    assert table.loc["plugin", "ari p"] == pytest.approx(wilcoxon([0.04] * 5).pvalue)
    assert table.loc["plugin", "par up/tie/down"] == "0/5/0" and np.isnan(table.loc["plugin", "par p"])
    diffs = [-0.01 * t for t in range(5)]
    assert table.loc["crp", "par diff"] == pytest.approx(np.mean(diffs))
    assert table.loc["crp", "par up/tie/down"] == "0/1/4"
    assert table.loc["crp", "par p"] == pytest.approx(wilcoxon(diffs, zero_method="zsplit").pvalue)
    # a trial the baseline lacks has no pair
    fewer = df[~((df["condition"] == "paper") & (df["trial"] == 14))]
    assert (condition_pairs(fewer, "paper")["pairs"] == 4).all()
    with pytest.raises(ValueError, match="baseline condition 'papr': no rows .*'paper'"):
        condition_pairs(df, "papr")


def test_report_pairs_with_the_grid_baseline_and_the_cli_option(tmp_path):
    from typer.testing import CliRunner

    from rescam.cli import app
    df = _selection_rows()
    (tmp_path / "trials.jsonl").write_text("\n".join(df.to_json(orient="records", lines=True).splitlines()) + "\n")
    text = write_report(tmp_path).read_text()
    assert "Conditions paired with the baseline" not in text     # no baseline declared, none guessed
    (tmp_path / "experiment.toml").write_text('[experiment]\nname = "x"\nbaseline = "paper"\n')
    text = write_report(tmp_path).read_text()
    assert "Conditions paired with the baseline condition 'paper'" in text
    pairs = pd.read_csv(tmp_path / "report" / "condition_pairs.csv").set_index("condition")
    assert pairs.loc["plugin", "ari diff"] == pytest.approx(0.04)
    # the option overrides the grid's baseline; a condition without rows is a one-line error
    result = CliRunner().invoke(app, ["report", str(tmp_path), "--baseline", "crp"])
    assert result.exit_code == 0, result.output
    assert set(pd.read_csv(tmp_path / "report" / "condition_pairs.csv")["condition"]) == {"paper", "plugin"}
    result = CliRunner().invoke(app, ["report", str(tmp_path), "--baseline", "long"])
    assert result.exit_code != 0 and "baseline condition 'long': no rows" in result.output
    with pytest.raises(ValueError, match="baseline condition 'long'"):
        write_report(tmp_path, out=tmp_path / "elsewhere", baseline="long")
    assert not (tmp_path / "elsewhere").exists()                              # failed before writing
    # a grid without [[conditions]] has nothing to pair
    plain = tmp_path / "plain"
    plain.mkdir()
    (plain / "trials.jsonl").write_text(df[df["condition"] == "paper"].drop(columns="condition")
                                        .to_json(orient="records", lines=True))
    with pytest.raises(ValueError, match="baseline 'paper': .* has no \\[\\[conditions\\]\\] rows"):
        write_report(plain, baseline="paper")
    # a declared baseline that has not run yet leaves the section out rather than failing the report
    (tmp_path / "experiment.toml").write_text('[experiment]\nname = "x"\nbaseline = "long"\n')
    assert "Conditions paired" not in write_report(tmp_path).read_text()
    assert not (tmp_path / "report" / "condition_pairs.csv").exists()      # the earlier report's is gone
