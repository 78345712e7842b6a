"""experiments/final_lm.py: both final LMs from one run of a grid cell, and their pairing."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import pytest

from test_iterative import tiny_experiment2_config

_PATH = Path(__file__).resolve().parents[1] / "experiments" / "final_lm.py"
_spec = importlib.util.spec_from_file_location("final_lm", _PATH)
final_lm = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(final_lm)


def test_the_selected_final_is_the_grid_row_and_the_pooled_one_is_final_lm_lists(tmp_path):
    """The script's "selected" final is the grid's row of the cell (same seeds), and its "lists"
    final is the row of the same cell run with iterative.final_lm = "lists"."""
    from rescam.trial import run_trial

    config, data = tiny_experiment2_config(tmp_path)
    record = final_lm.run_cell(str(config), "", "rescam+o", 3, 0)
    base = data["experiment"]["base_seed"]
    row = run_trial("rescam+o", 3, 0, base, data["rescam"], data["language"], data["experiment"]["per_concept"])
    for key in ("location_words", "object_words", "object_par", "ari", "reference_accuracy"):
        assert record["selected"][key] == row[key]
    data["rescam"]["iterative"]["final_lm"] = "lists"
    pooled = run_trial("rescam+o", 3, 0, base, data["rescam"], data["language"], data["experiment"]["per_concept"])
    for key in ("location_words", "object_words", "object_par", "ari", "reference_accuracy"):
        assert record["lists"][key] == pooled[key]
    assert record["true_words"] == [c["word"] for c in data["language"]["concepts"]]


def _record(trial, bar_a, bar_b, par_a, par_b):
    row = lambda bar, par: {"bar": bar, "object_par": par, "locations_exact": bar, "location_words": ["mae"],
                            "ari": 0.9, "par": 0.8, "reference_accuracy": 0.95}
    return {"config": "configs/x.toml", "condition": "", "method": "rescam+o", "candidates": 3, "trial": trial,
            "selected": row(bar_a, par_a), "lists": row(bar_b, par_b)}


def test_summarise_pairs_the_two_finals(tmp_path):
    """Gains and losses of the bar are counted per trial; 3 gains and no loss give McNemar's exact
    p = 0.25 (2 x 0.5^3)."""
    cases = [(False, True, 0.7, 0.9), (False, True, 0.8, 0.9), (False, True, 0.6, 0.95), (True, True, 0.9, 0.9),
             (False, False, 0.5, 0.4)]
    for t, case in enumerate(cases):
        (tmp_path / f"t{t}.json").write_text(json.dumps(_record(t, *case)))
    page = final_lm.summarise(tmp_path)
    assert "The bar: selected 1, lists 4 (3 gain, 0 lose; McNemar's exact p = 0.25)" in page
    assert "higher in 3, lower in 1" in page
    with pytest.raises(SystemExit, match="no trial JSON"):
        final_lm.summarise(tmp_path / "empty")
