"""Tests of rescam.scenes: format, arrays, eq. (1) geometry, simulators (Tables 4-7, 11). No JAX."""

from __future__ import annotations

import copy
import dataclasses
import json
import math
from collections import Counter

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rescam.scenes import (EXPERIMENT1, SceneArrays, SceneFormatError, from_arrays, load_scenes,
                           relative_location, relative_to_local, save_scenes, scene_set_from_arrays,
                           simulate, simulate_experiment1, simulate_experiment2, six_concepts_spec)
from rescam.scenes.io import dumps_scenes, loads_scenes
from rescam.scenes.simulate import TABLE6_PATTERNS

TWO_PI = 2 * math.pi


def doc(*scenes, **top):
    """A minimal valid document (one scene unless given)."""
    if not scenes:
        scenes = (scene(),)
    return {"format": "rescam-scenes/1", "meta": {}, "scenes": list(scenes), **top}


def scene(**over):
    base = {"id": "a", "candidates": [{"distance": 1.03, "angle": 0.12, "category": 3},
                                      {"distance": 2, "angle": -1.0}],
            "utterance": {"transcript": "kokowa migi dane"},
            "truth": {"concept": 7, "reference": 0, "location_word": "migi"}}
    base.update(over)
    return base


def bad(data, *, text=None) -> str:
    """The single-line message raised for ``data`` (a dict, or raw JSON ``text``)."""
    with pytest.raises(SceneFormatError) as info:
        loads_scenes(text if text is not None else json.dumps(data), source="f.json")
    msg = str(info.value)
    assert "\n" not in msg and msg.strip() == msg
    return msg


# ---------------------------------------------------------------- valid input, arrays

def test_minimal_document_to_arrays():
    a = loads_scenes(json.dumps(doc(scene(), scene(id="b", candidates=[{"distance": 0.5, "angle": 7.0}],
                                                    truth={"concept": -3}))))
    arr = a.to_arrays()
    assert (arr.n_scenes, arr.n_candidates) == (2, 2)
    assert arr.distance.dtype == np.float32 and arr.angle.dtype == np.float32
    assert arr.cand_mask.tolist() == [[True, True], [True, False]]
    assert arr.category.tolist() == [[3, -1], [-1, -1]]
    assert arr.distance[1, 1] == 0 and arr.angle[1, 1] == 0
    np.testing.assert_allclose(arr.angle[0, 1], TWO_PI - 1.0, rtol=1e-6)
    np.testing.assert_allclose(arr.angle[1, 0], 7.0 - TWO_PI, rtol=1e-5)
    assert arr.vocab == ("dane", "kokowa", "migi") and arr.vocab_size == 3
    assert arr.true_concept.tolist() == [1, 0]          # -3 < 7 -> dense 0, 1
    assert arr.true_reference.tolist() == [0, -1]
    assert arr.true_location_word == ("migi", None) and arr.scene_ids == ("a", "b")
    assert arr.x.shape == (2, 2, 2)


def test_angle_near_two_pi_stays_below_two_pi():
    arr = from_arrays([[1.0]], [[TWO_PI - 1e-12]], ["mae"])
    assert 0 <= float(arr.angle[0, 0]) < TWO_PI


def test_round_trip_save_load(tmp_path):
    original = simulate_experiment2(4, seed=3)
    path = tmp_path / "s.json"
    save_scenes(original, path)
    again = load_scenes(path)
    assert again == original
    a, b = original.to_arrays(), again.to_arrays()
    for name in ("distance", "angle", "cand_mask", "category", "words", "word_mask"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
    assert a.true_object_word == b.true_object_word


def test_round_trip_through_arrays(tmp_path):
    arr = simulate_experiment1(3, seed=5).to_arrays()
    back = scene_set_from_arrays(arr, meta={"from": "arrays"})
    save_scenes(back, tmp_path / "b.json")
    arr2 = load_scenes(tmp_path / "b.json").to_arrays(vocab=arr.vocab)
    for name in ("distance", "angle", "cand_mask", "category", "words", "word_mask", "true_concept",
                 "true_reference"):
        np.testing.assert_array_equal(getattr(arr, name), getattr(arr2, name))
    assert arr2.vocab == arr.vocab and arr2.scene_ids == arr.scene_ids


def test_given_vocab_and_with_words():
    s = loads_scenes(json.dumps(doc()))
    arr = s.to_arrays(vocab=("zzz", "migi", "dane", "kokowa"))
    assert arr.words[0].tolist() == [3, 1, 2] and arr.vocab_size == 4
    new = arr.with_words(np.array([[0, 0]], np.int32), np.array([[True, False]]), ("kokowamigi",))
    assert new.vocab == ("kokowamigi",) and arr.vocab_size == 4     # copy, original untouched
    with pytest.raises(SceneFormatError, match=r"^words: id outside"):
        arr.with_words(np.array([[5]], np.int32), np.array([[True]]), ("a",))


def test_from_arrays_and_validate_errors():
    arr = from_arrays([[1.0, 2.0], [0.5, 0.0]], [[0.1, 0.2], [0.3, 0.0]], ["mae dane", ["migi"]],
                      cand_mask=[[True, True], [True, False]], true_concept=[5, -1])
    assert isinstance(arr, SceneArrays) and arr.true_concept.tolist() == [0, -1]
    with pytest.raises(SceneFormatError, match=r"^distance: ragged rows"):
        from_arrays([[1.0, 2.0], [0.5]], [[0.1, 0.2], [0.3]], ["mae", "migi"])
    with pytest.raises(SceneFormatError, match=r"^distance: contains NaN at \[1, 0\]"):
        from_arrays([[1.0], [float("nan")]], [[0.0], [0.0]], ["mae", "migi"])
    broken = np.array(arr.distance)
    broken[1, 0] = np.nan
    with pytest.raises(SceneFormatError, match=r"^distance: contains NaN at \[1, 0\]$"):
        dataclasses.replace(arr, distance=broken).validate()
    with pytest.raises(SceneFormatError, match=r"^angle: dtype must be float32"):
        dataclasses.replace(arr, angle=arr.angle.astype(np.float64)).validate()
    with pytest.raises(SceneFormatError, match=r"^word_mask: shape"):
        dataclasses.replace(arr, word_mask=arr.word_mask[:, :1]).validate()


def test_geometry_scene_matches_candidates():
    geo = {"robot": [0, 2], "trainer": [0, 1], "objects": [[0, 0], [1, 0]], "categories": [1, 4]}
    sc = scene(geometry=geo)
    del sc["candidates"]
    arr = loads_scenes(json.dumps(doc(sc))).to_arrays()
    assert arr.category[0].tolist() == [1, 4]
    d, a = relative_location(geo["robot"], geo["trainer"], geo["objects"])
    np.testing.assert_allclose(arr.distance[0], d, rtol=1e-6)
    np.testing.assert_allclose(arr.angle[0], a, rtol=1e-6, atol=1e-7)
    np.testing.assert_allclose(arr.angle[0, 0], 0.0, atol=1e-7)


def test_lattice_only_scene_loads_but_has_no_arrays():
    s = loads_scenes(json.dumps(doc(scene(utterance={"lattice": "lat/s0.htk"}))))
    assert s.scenes[0].utterance.lattice == "lat/s0.htk"
    with pytest.raises(SceneFormatError, match=r"^scenes\[0\]\.utterance\.transcript: required"):
        s.to_arrays()


def test_vocab_missing_word_names_scene_and_field():
    s = loads_scenes(json.dumps(doc(scene(), scene(id="b", utterance={"transcript": "hidari"}))))
    with pytest.raises(SceneFormatError, match=r"^scenes\[1\]\.utterance\.transcript: word 'hidari'"):
        s.to_arrays(vocab=("kokowa", "migi", "dane"))


# ---------------------------------------------------------------- eq. (1) geometry

def test_angle_convention_cardinal_points():
    # object at origin, robot on +y: trainer between them -> 0; CCW from +y (trainer at -x) -> pi/2.
    robot, obj = [0.0, 3.0], [[0.0, 0.0]]
    for trainer, angle in (([0, 1], 0.0), ([-1, 0], math.pi / 2), ([0, -1], math.pi), ([1, 0], 3 * math.pi / 2)):
        d, a = relative_location(robot, trainer, obj)
        np.testing.assert_allclose(d, [1.0], atol=1e-12)
        np.testing.assert_allclose(a, [angle], atol=1e-12)
    np.testing.assert_allclose(relative_to_local(1.0, math.pi / 2), [-1.0, 0.0], atol=1e-12)


def test_angle_convention_each_object_has_its_own_frame():
    # robot at origin; object at (0, -2): its +y axis points to +y world; trainer at (0,-1) -> angle 0
    # object at (2, 0): +y' points to world -x, so +x' (= +y' turned clockwise) is world +y;
    # trainer at (2, -1) is at local -x -> pi/2 (= angle(obj->trainer) - angle(obj->robot) = -pi/2 - pi)
    d, a = relative_location([0, 0], [0, -1], [[0, -2], [2, 0]])
    np.testing.assert_allclose(a[0], 0.0, atol=1e-12)
    d, a = relative_location([0, 0], [2, -1], [[2, 0]])
    np.testing.assert_allclose(a[0], math.pi / 2, atol=1e-12)


coord = st.floats(-50, 50, allow_nan=False)


@settings(max_examples=200, deadline=None)
@given(robot=st.tuples(coord, coord), trainer=st.tuples(coord, coord),
       objects=st.lists(st.tuples(coord, coord), min_size=1, max_size=5),
       rot=st.floats(-10, 10), shift=st.tuples(coord, coord))
def test_geometry_invariant_under_rigid_motion(robot, trainer, objects, rot, shift):
    objects = [o for o in objects if math.dist(o, robot) > 1e-3]
    if not objects:
        return
    d0, a0 = relative_location(robot, trainer, objects)
    c, s = math.cos(rot), math.sin(rot)
    move = lambda p: (c * p[0] - s * p[1] + shift[0], s * p[0] + c * p[1] + shift[1])  # noqa: E731
    d1, a1 = relative_location(move(robot), move(trainer), [move(o) for o in objects])
    np.testing.assert_allclose(d1, d0, atol=1e-6)
    diff = np.angle(np.exp(1j * (a1 - a0)))
    np.testing.assert_allclose(diff[d0 > 1e-3], 0.0, atol=1e-5)


@settings(max_examples=200, deadline=None)
@given(dist=st.floats(0.01, 10), angle=st.floats(0, TWO_PI, exclude_max=True),
       obj=st.tuples(coord, coord), robot_dir=st.floats(-4, 4), robot_dist=st.floats(0.1, 20))
def test_geometry_inverts_eq1(dist, angle, obj, robot_dir, robot_dist):
    """x_n = x^O + R(f) x' (eq. 1), then back: recovers (l, theta)."""
    f = np.array([math.cos(robot_dir), math.sin(robot_dir)])      # +y' in world
    xhat = np.array([f[1], -f[0]])                                 # +x' in world
    local = relative_to_local(dist, angle)
    trainer = np.array(obj) + local[0] * xhat + local[1] * f
    robot = np.array(obj) + robot_dist * f
    d, a = relative_location(robot, trainer, [obj])
    np.testing.assert_allclose(d, [dist], rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose(np.angle(np.exp(1j * (a - angle))), [0.0], atol=1e-5)


# ---------------------------------------------------------------- simulators

def test_simulate_is_deterministic():
    assert dumps_scenes(simulate_experiment1(5, seed=11)) == dumps_scenes(simulate_experiment1(5, seed=11))
    assert dumps_scenes(simulate_experiment1(5, seed=11)) != dumps_scenes(simulate_experiment1(5, seed=12))


def test_experiment1_table5_counts():
    s = simulate_experiment1(3, seed=0)
    assert len(s.scenes) == 76
    words = Counter(sc.truth.location_word for sc in s.scenes)
    assert words == {"mae": 19, "ushiro": 19, "migi": 19, "hidari": 19}
    for w in words:
        used = Counter(" ".join("***" if x == w else x for x in sc.utterance.words)
                       for sc in s.scenes if sc.truth.location_word == w)
        assert used == Counter(TABLE6_PATTERNS)             # each Table 6 pattern exactly once
    concepts = {sc.truth.concept: sc.truth.location_word for sc in s.scenes}
    assert concepts == {0: "mae", 1: "ushiro", 2: "migi", 3: "hidari"}
    assert [sc.truth.concept for sc in s.scenes] != sorted(sc.truth.concept for sc in s.scenes)  # shuffled
    assert all(c.category is None for sc in s.scenes for c in sc.candidates)


def test_experiment1_distributions_and_distractor_ranges():
    arr = simulate_experiment1(10, seed=1, per_concept=60).to_arrays()
    n = np.arange(arr.n_scenes)
    ref = arr.true_reference
    is_ref = np.zeros(arr.distance.shape, bool)
    is_ref[n, ref] = True
    other_d, other_a = arr.distance[~is_ref], arr.angle[~is_ref]
    assert other_d.min() >= 0.1 and other_d.max() <= 5.0 and other_a.min() >= 0 and other_a.max() < TWO_PI
    assert abs(other_d.mean() - 2.55) < 0.1
    ref_d = arr.distance[n, ref]
    assert abs(ref_d.mean() - 1.0) < 0.03 and abs(ref_d.std() - 0.2) < 0.03 and ref_d.min() >= 0
    assert Counter(ref.tolist()).keys() == set(range(10))              # reference index uniform-ish
    for s, mean in enumerate((0, 90, 180, 270)):
        a = arr.angle[n, ref][arr.true_concept == s].astype(float)
        circ = math.degrees(np.angle(np.exp(1j * a).mean())) % 360
        assert min(abs(circ - mean), 360 - abs(circ - mean)) < 8


def test_general_spec_and_six_concepts():
    spec = six_concepts_spec()
    assert [c.mean_angle_deg for c in spec.concepts] == [0, 60, 120, 180, 240, 300]
    assert 5 <= len(spec.patterns) <= 8
    s = simulate(spec, 3, seed=2)
    assert len(s.scenes) == 6 * spec.per_concept
    assert set(s.to_arrays().true_concept.tolist()) == set(range(6))
    small = simulate(EXPERIMENT1, 2, seed=0, per_concept=3)
    assert len(small.scenes) == 12 and all(len(sc.candidates) == 2 for sc in small.scenes)
    with pytest.raises(ValueError):
        simulate(EXPERIMENT1, 0, seed=0)


def test_experiment2_objects():
    s = simulate_experiment2(5, seed=4)
    objs = ("terebi", "seNpuuki", "sukuriiN", "tsukue", "pasokoN")
    assert len(s.scenes) == 76
    for sc in s.scenes:
        t = sc.truth
        words = sc.utterance.words
        k = words.index(t.object_word)
        assert words[k + 1] in ("no", "yori") and words[k + 2] == t.location_word
        assert sc.candidates[t.reference].category == objs.index(t.object_word)
        assert all(0 <= c.category < 5 for c in sc.candidates)
    arr = s.to_arrays()
    assert arr.true_object_word is not None and (arr.category >= 0).all()


# ---------------------------------------------------------------- one test per bad input

def test_bad_nan_distance():
    text = json.dumps(doc()).replace('"distance": 2', '"distance": NaN')
    msg = bad(None, text=text)
    assert msg == "scenes[0].candidates[1].distance: must be a finite number >= 0, got nan"


def test_bad_negative_distance():
    d = doc(scene(), scene(candidates=[{"distance": -0.5, "angle": 0}], id="b"))
    assert bad(d) == "scenes[1].candidates[0].distance: must be a finite number >= 0, got -0.5"


def test_bad_infinite_angle():
    text = json.dumps(doc()).replace('"angle": 0.12', '"angle": Infinity')
    assert bad(None, text=text).startswith("scenes[0].candidates[0].angle: must be a finite number")


def test_bad_empty_candidates():
    msg = bad(doc(scene(candidates=[])))
    assert msg.startswith("scenes[0].candidates: ") and "J=0" in msg


def test_bad_ragged_geometry():
    geo = {"robot": [0, 2], "trainer": [0, 1], "objects": [[0, 0], [1, 0]], "categories": [1]}
    s = scene(geometry=geo)
    del s["candidates"]
    msg = bad(doc(s))
    assert msg.startswith("scenes[0].geometry.categories: ragged geometry") and "2 objects" in msg


def test_bad_geometry_point_length():
    s = scene(geometry={"robot": [0, 2, 5], "trainer": [0, 1], "objects": [[0, 0]]})
    del s["candidates"]
    assert bad(doc(s)).startswith("scenes[0].geometry.robot: ")


def test_bad_robot_on_object():
    s = scene(geometry={"robot": [1, 0], "trainer": [0, 1], "objects": [[0, 0], [1, 0]]})
    del s["candidates"]
    msg = bad(doc(s))
    assert msg.startswith("scenes[0].geometry.objects: object 1 coincides with the robot")


def test_bad_both_candidates_and_geometry():
    s = scene(geometry={"robot": [0, 2], "trainer": [0, 1], "objects": [[0, 0]]})
    assert bad(doc(s)) == ("scenes[0].candidates: exactly one of 'candidates' or 'geometry' is required, "
                           "got both")


def test_bad_missing_transcript():
    msg = bad(doc(scene(utterance={})))
    assert msg.startswith("scenes[0].utterance.transcript: required")


def test_bad_empty_transcript():
    assert bad(doc(scene(utterance={"transcript": "   "}))) == \
        "scenes[0].utterance.transcript: must contain at least one word, got '   '"


def test_bad_non_romaji_word():
    msg = bad(doc(scene(utterance={"transcript": "kokowa mi-gi"})))
    assert msg.startswith("scenes[0].utterance.transcript: word 1 must be romaji") and "'mi-gi'" in msg


def test_bad_string_distance():
    d = doc(scene(candidates=[{"distance": "1.0", "angle": 0.0}]))
    assert bad(d) == "scenes[0].candidates[0].distance: input should be a valid number, got '1.0'"


def test_bad_candidates_not_a_list():
    d = doc(scene(candidates={"distance": 1.0, "angle": 0.0}))
    assert bad(d).startswith("scenes[0].candidates: input should be a valid list")


def test_bad_float_category():
    d = doc(scene(candidates=[{"distance": 1.0, "angle": 0.0, "category": 1.0}]))
    assert bad(d).startswith("scenes[0].candidates[0].category: input should be a valid integer")


def test_bad_unknown_key():
    d = doc(scene(candidates=[{"distance": 1.0, "angle": 0.0, "colour": "red"}]))
    assert bad(d) == "scenes[0].candidates[0].colour: unknown key (allowed: distance, angle, category)"


def test_bad_unknown_top_level_key():
    assert bad(doc(extra=1)).startswith("extra: unknown key (allowed: format, meta, scenes)")


def test_bad_format_string():
    assert bad(doc(format="rescam-scenes/2")) == "format: must be 'rescam-scenes/1', got 'rescam-scenes/2'"


def test_bad_missing_format():
    d = doc()
    del d["format"]
    assert bad(d) == "format: required field is missing"


def test_bad_json_syntax():
    msg = bad(None, text='{"format": "rescam-scenes/1",\n "scenes": [}')
    assert msg.startswith("f.json: invalid JSON at line 2 column")


def test_bad_duplicate_json_key():
    msg = bad(None, text='{"format": "rescam-scenes/1", "format": "rescam-scenes/1", "scenes": []}')
    assert msg == "f.json: duplicate key 'format' in a JSON object"


def test_bad_reference_out_of_range():
    d = doc(scene(), scene(id="b", truth={"concept": 1, "reference": 2}))
    assert bad(d) == "scenes[1].truth.reference: must be in [0, 2) (J=2), got 2"


def test_bad_no_scenes():
    assert bad(doc()  | {"scenes": []}).startswith("scenes: must contain at least one scene")


def test_bad_duplicate_scene_id():
    assert bad(doc(scene(), scene())) == "scenes[1].id: duplicate id 'a' (also scenes[0])"


def test_several_errors_are_counted_on_one_line():
    d = doc(scene(candidates=[{"distance": -1, "angle": "x"}], utterance={}))
    msg = bad(d)
    assert msg.startswith("scenes[0].candidates[0].distance: ") and msg.endswith("more errors)")


def test_load_scenes_file_error_names_file(tmp_path):
    p = tmp_path / "broken.json"
    p.write_text("{not json")
    with pytest.raises(SceneFormatError, match=r"broken\.json: invalid JSON at line 1 column 2"):
        load_scenes(p)


def test_simulated_documents_are_independent_copies():
    a = simulate_experiment1(2, seed=0, per_concept=1)
    b = copy.deepcopy(a)
    b.scenes[0].candidates[0].distance = 99.0
    assert a.scenes[0].candidates[0].distance != 99.0
