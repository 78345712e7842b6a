"""The summary of experiments/list_selection.py: which list each score would pick, counted from
the per-iteration records (no fit here; the records' shape is what run_cell writes)."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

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
