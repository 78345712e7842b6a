"""experiments/appendixB_support.py: the scenes whose reference eq. (2)'s support fixes (a candidate
beyond e cannot be a distractor), counted on hand-made scenes and on the shipped Appendix B grid."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest

from rescam.scenes.schema import SceneSet

ROOT = Path(__file__).resolve().parents[1]
_spec = importlib.util.spec_from_file_location("appendixB_support", ROOT / "experiments" / "appendixB_support.py")
support = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(support)


def _scene(distances, reference):
    return {"candidates": [{"distance": d, "angle": 0.0} for d in distances],
            "utterance": {"transcript": "migi"}, "truth": {"concept": 0, "reference": reference}}


def test_forced_share_counts_only_a_lone_reference_beyond_e():
    scenes = SceneSet.model_validate({"format": "rescam-scenes/1", "scenes": [
        _scene([6.0, 1.0, 2.0], 0),     # the reference alone beyond 5 m: fixed
        _scene([6.0, 5.5, 2.0], 0),     # two candidates beyond 5 m: not fixed by the support
        _scene([1.0, 6.0, 2.0], 0),     # a distractor beyond e (impossible under eq. 2): not counted
        _scene([4.9, 1.0, 2.0], 0),     # nothing beyond e
    ]})
    assert support.forced_share(scenes, 5.0) == pytest.approx(0.25)
    assert support.forced_share(scenes, 10.0) == 0.0


def test_appendixB_grid_fixes_every_reference_beyond_six_metres_and_none_below_five():
    rows = {r["condition"]: r for r in support.support_table(ROOT / "configs" / "appendixB.toml")}
    assert len(rows) == 20 and all(r["e"] == 5.0 and r["trials"] == 10 for r in rows.values())
    for d in (1, 2, 3, 4):              # distractors U(0.1, 5) m and references N(d, 0.2^2): none beyond 5 m
        assert rows[f"d{d:02d}_mh100"]["max"] == 0.0
    assert 0.3 < rows["d05_mh100"]["mean"] < 0.7       # about half the references at 5 m exceed it
    for d in (6, 7, 8, 9, 10):          # 5 sd above e: every reference, every trial
        assert rows[f"d{d:02d}_mh1000"]["min"] == 1.0
