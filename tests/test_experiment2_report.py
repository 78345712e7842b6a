"""The Experiment II sections of the grid report (evaluation/experiment2.py): Student's t-tests
equal scipy's on the rows, the claims follow the means, Table 12 aggregates the object words."""

import json

import numpy as np
import pandas as pd
import pytest
from scipy.stats import ttest_ind

from rescam.evaluation import experiment2 as e2
from rescam.evaluation.report import load_rows, write_report

from test_report import make_row

OBJECTS = ["terebi", "seNpuuki"]


def _rows():
    rng = np.random.default_rng(3)
    rows = []
    for method, base in (("rescam", 0.5), ("rescam+o", 0.7)):
        for j in (3, 10):
            for t in range(5):
                ari, par, ref = base - 0.02 * j + rng.normal(0, 0.05, 3)
                row = make_row(method, j, t, float(ari), float(par), float(ref))
                if method == "rescam+o":
                    learned = {"terebi": "terebi", "seNpuuki": "seNpuki" if t < 3 else "seNpuuki"}
                    pars = {"terebi": 1.0, "seNpuuki": 0.875 if t < 3 else 1.0}
                    row.update(object_words=learned, object_par_by_word=pars, object_par=float(np.mean(list(pars.values()))),
                               learned_object_words=list(learned.values()))
                rows.append(row)
    return rows


@pytest.fixture
def grid(tmp_path):
    (tmp_path / "trials.jsonl").write_text("\n".join(json.dumps(r) for r in _rows()) + "\n")
    return tmp_path


def test_t_tests_equal_scipy(grid):
    df = load_rows(grid)
    tests = e2.t_tests(df).set_index(["n_candidates", "metric"])
    for j in (3, 10):
        for metric in ("ari", "par", "reference_accuracy"):
            a = df[(df.method == "rescam") & (df.n_candidates == j)][metric]
            b = df[(df.method == "rescam+o") & (df.n_candidates == j)][metric]
            ref = ttest_ind(b, a)
            assert tests.loc[(j, metric), "p_value"] == pytest.approx(ref.pvalue)
            assert tests.loc[(j, metric), "diff"] == pytest.approx(b.mean() - a.mean())
    claims = e2.claims(e2.t_tests(df), df)
    assert set(claims["J"].astype(str)) >= {"10"} and bool(claims.iloc[0]["holds (mean)"])
    fall = claims.set_index("claim").loc["reference accuracy of rescam falls with J"]
    ref = df[df.method == "rescam"].groupby("n_candidates")["reference_accuracy"].mean()
    assert fall["J"] == "3 -> 10"
    assert fall["holds (mean)"] == f"{ref[3]:.3f} -> {ref[10]:.3f} ({ref[10] - ref[3]:+.3f})"


def test_table12_and_success(grid):
    df = load_rows(grid)
    table = e2.object_word_table(df).set_index(["J", "correct"])
    assert table.loc[(3, "seNpuuki"), "estimated (most common)"] == "seNpuki"
    assert table.loc[(3, "seNpuuki"), "exact"] == pytest.approx(0.4)
    assert table.loc[(3, "seNpuuki"), "PAR"] == pytest.approx((3 * 0.875 + 2) / 5)
    ok = e2.object_success(df).set_index("J")
    assert ok.loc[3, "location exact and object PAR >= 0.85"] == 5      # 0.9375 >= 0.85 in every trial


def test_report_has_the_experiment2_sections(grid):
    text = write_report(grid).read_text()
    assert "Student's t-tests" in text and "Table 12" in text
    # Sec. 5.3's orderings name Baseline, CLM, MI and TRUEWORDS, none of which Experiment II runs
    assert "## Orderings" not in text
    assert len(pd.read_csv(grid / "report" / "ttests.csv")) == 6
