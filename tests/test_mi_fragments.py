"""The word lists of experiments/mi_fragments.py (the eq. 16 fragment check): no fit here, only
that the two lists spell the same utterances and that the noise hits location words alone."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np

from rescam.scenes.simulate import EXPERIMENT1, simulate

_PATH = Path(__file__).resolve().parents[1] / "experiments" / "mi_fragments.py"
_spec = importlib.util.spec_from_file_location("mi_fragments", _PATH)
mi_fragments = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(mi_fragments)


def test_split_list_spells_the_whole_list_and_noise_touches_location_words_only():
    scenes = simulate(EXPERIMENT1, 3, 7, None)
    whole, split = mi_fragments.make_lists(scenes, 0.5, np.random.default_rng(7))
    changed = 0
    for sc, w, s in zip(scenes.scenes, whole, split):
        assert "".join(w) == "".join(s) and len(s) == len(w) + 1
        loc = sc.truth.location_word
        truth = sc.utterance.transcript.split()
        i = truth.index(loc)
        assert w[:i] == truth[:i] and w[i + 1:] == truth[i + 1:]      # carriers untouched
        assert s[i] + s[i + 1] == w[i] and s[i] in mi_fragments.POOL + tuple(
            x[0] for x in mi_fragments.SYLLABLES.values())
        changed += w[i] != loc
    # q = 0.5 over 76 scenes: 38 expected, sd 4.4; [24, 52] is a 3-sd band (seed fixed)
    assert 24 <= changed <= 52
    clean, _ = mi_fragments.make_lists(scenes, 0.0, np.random.default_rng(7))
    assert clean == [sc.utterance.transcript.split() for sc in scenes.scenes]
