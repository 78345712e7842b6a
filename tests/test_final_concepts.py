"""experiments/final_concepts.py: the per-concept view of a final fit, on a hand-made result
(no fit here; the fields are those of rescam.learn.LearnResult and rescam.scenes.schema)."""

from __future__ import annotations

import importlib.util
import math
from pathlib import Path
from types import SimpleNamespace

import numpy as np

from rescam.scenes.schema import SceneSet

_PATH = Path(__file__).resolve().parents[1] / "experiments" / "final_concepts.py"
_spec = importlib.util.spec_from_file_location("final_concepts", _PATH)
final_concepts = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(final_concepts)


def test_concept_rows_list_scenes_words_counts_and_references():
    scenes = SceneSet.model_validate({"format": "rescam-scenes/1", "scenes": [
        {"candidates": [{"distance": 1.0, "angle": a}, {"distance": 2.0, "angle": 1.0}],
         "utterance": {"transcript": "mae"}, "truth": {"concept": 0, "reference": 0}}
        for a in (0.1, -0.5, 3.0)]})
    est = SimpleNamespace(weights=np.array([2 / 3, 1 / 3]), partition=np.array([0, 1, 0]),
                          reference=np.array([0, 1, 0]), nu=np.array([0.0, -0.5]), kappa=np.array([14.0, 20.0]),
                          phi=np.array([[0.7, 0.2, 0.1], [0.1, 0.1, 0.8]]), vocab=("mae", "wa", "amae"))
    arrays = SimpleNamespace(true_location_word=("mae", "mae", "mae"), true_reference=np.array([0, 0, 0]))
    result = SimpleNamespace(final=SimpleNamespace(estimate=est, arrays=arrays),
                             final_words=[["koko", "mae"], ["koko", "amae"], ["mae"]])
    rows = final_concepts.concept_rows(result, scenes)
    assert [r["size"] for r in rows] == [2, 1]
    assert rows[0]["top_words"][0] == ("mae", 0.7) and rows[1]["top_words"][0] == ("amae", 0.8)
    lone = rows[1]["scenes"][0]
    assert lone["scene"] == 1 and lone["reference_ok"] is False
    assert lone["words"] == [("koko", 2), ("amae", 1)]          # counts over the whole final corpus
    assert lone["true_angle_deg"] == math.degrees(-0.5) % 360.0
    page = final_concepts.markdown(rows, "hand-made")
    assert "## Concept 1: 1 scenes, nu 331 deg, kappa 20.0" in page and "koko (2) amae (1)" in page
