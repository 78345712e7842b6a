"""rescam.locate: eq. (24) (location -> word) and its reverse (word -> location density) on a learned run."""

from __future__ import annotations

import math

import numpy as np
import pytest

from rescam.config import load_config
from rescam.learn import learn, write_run
from rescam.locate import describe, load_posterior, local_to_world, locate, save_heatmap, word_probabilities
from rescam.scenes import Geometry, Scene, Truth, Utterance, relative_location, simulate_experiment1

# Table 4: mean angles (deg) in the docs/scene-format.md convention; distance mean 1.0 m, sd 0.2 m.
TABLE4 = {"mae": 0.0, "ushiro": 90.0, "migi": 180.0, "hidari": 270.0}


def _angle_gap(a: float, b: float) -> float:
    return abs((a - b + 180.0) % 360.0 - 180.0)


@pytest.fixture(scope="session")
def run_dir(tmp_path_factory):
    """One learned Experiment I run (J = 3, seed 0, the default 50 + 100 sweeps, 2 chains)."""
    cfg = load_config(None, {"inference.num_chains": 2, "inference.seed": 0})
    out = tmp_path_factory.mktemp("locate_run")
    write_run(learn(simulate_experiment1(3, seed=0), cfg), out, cfg)
    return out


@pytest.mark.parametrize("word", sorted(TABLE4))
def test_locate_peak_matches_table4(run_dir, word):
    r = locate(run_dir, word)
    assert _angle_gap(r.peak_angle_deg, TABLE4[word]) <= 15.0, r.to_dict()
    assert abs(r.peak_distance - 1.0) <= 0.2, r.to_dict()
    assert _angle_gap(r.polar_peak_angle_deg, TABLE4[word]) <= 15.0
    assert abs(r.polar_peak_distance - 1.0) <= 0.2
    # peak fields agree with each other and with the convention x' = l (-sin theta, cos theta)
    th = math.radians(r.peak_angle_deg)
    assert np.allclose([r.peak_x, r.peak_y], [-r.peak_distance * math.sin(th), r.peak_distance * math.cos(th)])
    assert r.density.shape == (r.ys.size, r.xs.size) and np.all(r.density >= 0)
    assert r.peak_density == pytest.approx(r.density.max())
    assert 0.98 < r.mass <= 1.0 + 1e-6           # a proper density; the default grid holds nearly all of it
    assert 0.1 < r.word_probability < 0.5         # four equally common location words


def test_describe_at_migi_mean_location(run_dir):
    th = math.radians(TABLE4["migi"])
    x, y = -math.sin(th), math.cos(th)            # Table 4's migi mean: 1.0 m at 180 deg, i.e. (0, -1)
    for method in ("posterior", "point"):
        ranked = describe(run_dir, x, y, method=method)
        assert ranked[0][0] == "migi", ranked[:3]
        assert ranked[0][1] > 0.5
        probs = [p for _, p in ranked]
        assert probs == sorted(probs, reverse=True)
        assert sum(probs) == pytest.approx(1.0)
        assert len(ranked) == len(load_posterior(run_dir).vocab)


def test_describe_every_table4_word(run_dir):
    ths = np.radians([TABLE4[w] for w in TABLE4])
    p = word_probabilities(run_dir, -np.sin(ths), np.cos(ths))
    vocab = load_posterior(run_dir).vocab
    assert [vocab[i] for i in np.argmax(p, axis=1)] == list(TABLE4)


def test_unknown_word(run_dir):
    with pytest.raises(ValueError) as err:
        locate(run_dir, "sotogawa")
    msg = str(err.value)
    assert "'sotogawa'" in msg
    for w in TABLE4:
        assert w in msg


def test_not_a_run(tmp_path):
    with pytest.raises(FileNotFoundError, match="posterior.nc"):
        locate(tmp_path, "migi")


def test_explicit_grid(run_dir):
    xs = np.linspace(-1.5, 1.5, 61)
    r = locate(run_dir, "ushiro", grid=(xs, xs[::2].copy()))
    assert r.density.shape == (31, 61)
    assert _angle_gap(r.peak_angle_deg, TABLE4["ushiro"]) <= 15.0
    with pytest.raises(ValueError, match="grid"):
        locate(run_dir, "ushiro", grid=1)


def test_world_coordinates(run_dir):
    geometry = {"robot": [3.0, 1.0], "objects": [[0.0, 0.0], [1.5, -0.5]]}
    r = locate(run_dir, "hidari", grid=80, scene=geometry, reference=1)
    assert r.world["reference"] == 1
    # eq. (1) round trip: the world peak maps back to the local peak
    dist, ang = relative_location(geometry["robot"], r.world["peak"], [geometry["objects"][1]])
    assert dist[0] == pytest.approx(r.peak_distance)
    assert _angle_gap(math.degrees(ang[0]), r.peak_angle_deg) < 1e-6
    assert r.world["grid_x"].shape == r.density.shape
    assert np.allclose(local_to_world(np.array([0.0, 1.0]), [0, 2], [0, 0]), [0, 1])
    with pytest.raises(ValueError, match="reference"):
        locate(run_dir, "hidari", grid=20, scene=geometry)   # two objects, no truth: index needed
    scene = Scene(geometry=Geometry(robot=[3.0, 1.0], trainer=[2.0, -1.0], objects=geometry["objects"]),
                  utterance=Utterance(transcript="kokowa hidari desu"), truth=Truth(reference=1))
    rs = locate(run_dir, "hidari", grid=80, scene=scene)            # reference from truth
    assert rs.world["reference"] == 1 and np.allclose(rs.world["peak"], r.world["peak"])
    relative = simulate_experiment1(3, seed=0).scenes[0]              # candidates form: no world frame
    with pytest.raises(ValueError, match="no world geometry"):
        locate(run_dir, "hidari", grid=20, scene=relative)


def test_save_heatmap(run_dir, tmp_path):
    r = locate(run_dir, "migi", grid=60)
    path = save_heatmap(r, tmp_path / "figs" / "migi.png")
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    rw = locate(run_dir, "migi", grid=60, scene={"robot": [0, 2], "objects": [[0, 0]]})
    assert save_heatmap(rw, tmp_path / "migi_world.png").stat().st_size > 1000


def test_find_scene(tmp_path):
    from rescam.locate import find_scene
    from rescam.scenes import save_scenes

    scenes = simulate_experiment1(3, seed=0)
    save_scenes(scenes, tmp_path / "s.json")
    first = find_scene(tmp_path / "s.json", 0)
    assert find_scene(scenes, scenes.scenes[0].id or 'scenes[0]') == first
    with pytest.raises(ValueError, match="no scene with id"):
        find_scene(scenes, "nope")


# --- ReSCAM+O: eq. (25) and locate --object ---------------------------------------------------

@pytest.fixture(scope="session")
def object_run_dir(tmp_path_factory):
    """One ReSCAM+O run on Experiment II transcripts (J = 3, seed 0, 2 chains)."""
    from rescam.scenes.simulate import simulate_experiment2

    cfg = load_config(None, {"inference.num_chains": 2, "inference.seed": 0})
    out = tmp_path_factory.mktemp("locate_object_run")
    write_run(learn(simulate_experiment2(3, seed=0), cfg, objects=True), out, cfg)
    return out


def test_describe_object_gives_table11_words(object_run_dir, run_dir):
    from rescam.locate import describe_object, object_category_probabilities
    from rescam.scenes.simulate import TABLE11_OBJECT_WORDS

    for k, word in enumerate(TABLE11_OBJECT_WORDS):
        top, p = describe_object(object_run_dir, k)[0]
        assert top == word and p > 0.5, (k, top, p)
        assert int(np.argmax(object_category_probabilities(object_run_dir, word))) == k
    with pytest.raises(ValueError, match="category"):
        describe_object(object_run_dir, 5)
    with pytest.raises(ValueError, match="not a ReSCAM\\+O run"):
        describe_object(run_dir, 0)                          # a ReSCAM run has no object words


def test_locate_with_an_object_word_picks_that_object(object_run_dir):
    from rescam.scenes.simulate import TABLE11_OBJECT_WORDS

    geometry = Geometry(robot=[0.0, 3.0], trainer=[1.0, 0.0], objects=[[-2.0, 0.0], [1.0, 1.0], [2.5, -1.0]],
                        categories=[2, 0, 4])
    for word, j in (("terebi", 1), ("sukuriiN", 0), ("pasokoN", 2)):
        assert word in TABLE11_OBJECT_WORDS
        r = locate(object_run_dir, "migi", grid=40, scene=geometry, object_word=word)
        assert r.world["reference"] == j
    with pytest.raises(ValueError, match="object"):
        locate(object_run_dir, "migi", grid=40, scene=geometry, object_word="terebi", reference=0)
