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


def test_the_last_final_is_the_row_of_the_conditions_final_settings(tmp_path):
    """With iterative.final_unglue, final_unglue_scope = "lists" and final_object_words in the
    condition, the script computes the finals "unglued", "pooled" and "objects" too; the last is
    the row of the cell run with final_lm = "lists" and those settings, and its "selected" final
    is still the grid's row (the run itself is the paper's final)."""
    from rescam.grid import experiment_from_dict, experiment_to_toml
    from rescam.trial import run_trial

    config, data = tiny_experiment2_config(tmp_path)
    data["rescam"]["iterative"].update(final_unglue=1, final_unglue_scope="lists", final_object_words=1)
    config.write_text(experiment_to_toml(experiment_from_dict(data)))
    record = final_lm.run_cell(str(config), "", "rescam+o", 3, 0)
    assert {"selected", "lists", "unglued", "pooled", "objects"} <= set(record)
    base, lang, per = data["experiment"]["base_seed"], data["language"], data["experiment"]["per_concept"]
    data["rescam"]["iterative"].update(final_lm="lists")
    objects = run_trial("rescam+o", 3, 0, base, data["rescam"], lang, per)
    data["rescam"]["iterative"].update(final_lm="selected", final_unglue=0, final_object_words=0)
    selected = run_trial("rescam+o", 3, 0, base, data["rescam"], lang, per)
    for key in ("location_words", "object_words", "object_par", "ari", "reference_accuracy"):
        assert record["objects"][key] == objects[key]
        assert record["selected"][key] == selected[key]


def test_final_settings_add_one_step_at_a_time():
    from rescam.config import IterativeSettings

    assert final_lm.final_settings(IterativeSettings()) == {"lists": (0, "list", 0)}
    assert final_lm.final_settings(IterativeSettings(final_unglue=3)) == {"lists": (0, "list", 0),
                                                                          "unglued": (3, "list", 0)}
    full = IterativeSettings(final_unglue=3, final_unglue_scope="lists", final_object_words=2)
    assert final_lm.final_settings(full) == {"lists": (0, "list", 0), "unglued": (3, "list", 0),
                                             "pooled": (3, "lists", 0), "objects": (3, "lists", 2)}
    # object words alone: the location words stay as the lists have them
    assert final_lm.final_settings(IterativeSettings(final_object_words=2))["objects"] == (0, "list", 2)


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
    assert "lists against unglued" not in page
    assert "higher in 3, lower in 1" in page
    with pytest.raises(SystemExit, match="no trial JSON"):
        final_lm.summarise(tmp_path / "empty")


def test_summarise_pairs_lists_with_unglued_where_every_run_has_it(tmp_path):
    for t, (a, b) in enumerate([(False, True), (False, True), (True, True)]):
        rec = _record(t, True, a, 0.9, 0.9)
        rec["unglued"] = {**rec["lists"], "bar": b, "locations_exact": b}
        (tmp_path / f"t{t}.json").write_text(json.dumps(rec))
    page = final_lm.summarise(tmp_path)
    assert "lists against unglued" in page
    assert "The bar: lists 1, unglued 3 (2 gain, 0 lose; McNemar's exact p = 0.5)" in page
