"""experiments/list_selection.py: the summary of which list each score would pick, counted from
per-iteration records; the ReSCAM+O bar at the last iteration; the page; and run_cell on one tiny
ReSCAM+O cell against the grid's row."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import numpy as np

_PATH = Path(__file__).resolve().parents[1] / "experiments" / "list_selection.py"
_spec = importlib.util.spec_from_file_location("list_selection", _PATH)
list_selection = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(list_selection)

TRUE = ["mae", "ushiro", "migi", "hidari"]


def _record(g, scores, types, plugin, exact):
    return {"iteration": g, "scores": scores, "selected": max(range(len(scores)), key=scores.__getitem__),
            "words": [["w"]] * len(scores), "exact": exact, "types": types, "plug-in": plugin}


def test_summary_counts_the_iterations_each_score_picks_an_all_exact_list(tmp_path):
    nan = float("nan")
    runs = {
        # eq. (16) picks list 0 (3 exact) twice; types and plug-in pick list 1 (4 exact) at g = 1 only
        "rescam": [_record(1, [2.0, 1.0], [0.1, 0.9], [0.2, 0.8], [3, 4]),
                   _record(2, [2.0, 1.0], [0.9, 0.1], [0.9, 0.2], [3, 4])],
        # ReSCAM+O: no other readings (NaN), eq. (16) picks the all-exact list at the last iteration
        "rescam_o": [_record(1, [1.0, 2.0], [nan, nan], [nan, nan], [2, 4])],
    }
    for name, its in runs.items():
        final = TRUE if name == "rescam_o" else ["mae", "ushi", "migi", "dari"]
        (tmp_path / f"{name}.json").write_text(json.dumps({"true_words": TRUE, "final_words": final,
                                                           "iterations": its}))
    rows = {line.split(" | ")[0].strip("| "): line for line in list_selection.summarise(tmp_path).splitlines()}
    assert rows["rescam"] == "| rescam | 2/4 | 0/2 | 1/2 | 1/2 | no / no / no | 1.0 |"
    assert rows["rescam_o"] == "| rescam_o | 4/4 | 1/1 | - | - | yes / - / - | 1.0 |"


def test_object_par_is_the_mean_phoneme_accuracy_per_category():
    # 'paso' for 'pasokoN' keeps 4 of 7 phonemes; the other word is exact
    assert list_selection.object_par(["terebi", "paso"], ["terebi", "pasokoN"]) == (1 + 4 / 7) / 2


def test_object_summary_tells_a_selection_miss_from_a_bar_no_list_meets(tmp_path):
    """At the last iteration: run "miss" has one list of three with every location word exact and
    object PAR >= 0.85 but selects another; in run "none" no list meets both (one has the words, the
    other the object PAR). ReSCAM runs (no object PAR) get no row."""
    def last(exact, par, selected):
        rec = _record(5, [0.0] * len(exact), [float("nan")] * len(exact), [float("nan")] * len(exact), exact)
        return {**rec, "selected": selected, "object_par": par}
    runs = {"miss": (last([4, 4, 3], [0.80, 0.90, 0.95], 0), TRUE, 0.81),
            "none": (last([4, 3], [0.60, 0.95], 1), ["mae", "ushi", "migi", "hidari"], 0.95),
            "rescam": (_record(1, [1.0], [0.5], [0.5], [4]), TRUE, None)}
    for name, (rec, final, fpar) in runs.items():
        (tmp_path / f"{name}.json").write_text(json.dumps({"true_words": TRUE, "final_words": final,
                                                           "final_object_par": fpar, "iterations": [rec]}))
    rows = {line.split(" | ")[0].strip("| "): line for line in list_selection.object_summary(tmp_path).splitlines()}
    assert rows["miss"] == "| miss | no | no | 1/3 | 2/3 | 2/3 | 0.800 / 0.950 |"
    assert rows["none"] == "| none | no | no | 0/2 | 1/2 | 1/2 | 0.950 / 0.950 |"
    assert "rescam" not in rows


def test_iteration_page_shows_each_lists_object_words_for_rescam_o():
    """ReSCAM+O records carry each list's eq. (25) words and how many match the true ones; the
    page lists them beside the location words, best score first (ReSCAM pages keep six columns)."""
    rec = _record(3, [1.0, 2.0], [float("nan")] * 2, [float("nan")] * 2, [4, 3])
    rec.update(object_words=[["terebi", "paso"], ["terebi", "pasokoN"]], object_exact=[1, 2])
    lines = list_selection._iteration_md(rec, 4)
    assert lines[0] == "### Iteration 3 (selected: list 1)"
    assert lines[2].endswith("| object words exact | object words (eq. 25, per category) |")
    assert lines[4] == "| 1 **selected** | 2.000 | nan | nan | 3 | w | 2 | terebi pasokoN |"
    assert lines[5] == "| 0 | 1.000 | nan | nan | 4 | w | 1 | terebi paso |"
    plain = list_selection._iteration_md(_record(1, [1.0], [0.5], [0.5], [4]), 4)
    assert plain[2].endswith("| location words |") and plain[4] == "| 0 **selected** | 1.000 | 0.500 | 0.500 | 4 | w |"


def test_run_cell_records_each_lists_object_words_and_matches_the_grid_row(tmp_path):
    """run_cell on a ReSCAM+O cell (Experiment II's language, J = 3, test_iterative's tiny settings:
    bookkeeping, not quality): every iteration records each list's eq. (25) word per category and
    its count of true words, and the cell ends with the same location words as the grid's own row
    for it (same seeds)."""
    from rescam.grid import run_grid
    from test_iterative import tiny_experiment2_config

    config, data = tiny_experiment2_config(tmp_path)
    records, final_words, true_words, final_object_par = list_selection.run_cell(str(config), "", "rescam+o", 3, 0)
    objects = list(data["language"]["object_words"])
    assert true_words == ["mae", "ushiro", "migi", "hidari"] and [r["iteration"] for r in records] == [1, 2]
    for rec in records:
        assert len(rec["scores"]) == len(rec["words"]) == len(rec["object_words"]) == 3
        assert all(len(o) == len(objects) for o in rec["object_words"])
        assert rec["object_exact"] == [sum(a == b for a, b in zip(o, objects)) for o in rec["object_words"]]
        assert rec["object_par"] == [list_selection.object_par(o, objects) for o in rec["object_words"]]
        assert rec["exact"] == [list_selection.exact_count(w, true_words) for w in rec["words"]]
        assert rec["selected"] == int(np.argmax(rec["scores"]))       # the config's selection: eq. (16)
    table = run_grid(config, tmp_path / "grid", workers=1, progress=False)
    assert list(table["location_words"].iloc[0]) == final_words
    assert table["object_par"].iloc[0] == final_object_par
