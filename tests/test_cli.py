"""The command line: --help everywhere, one-line errors naming the field with nothing written, and a
short end-to-end `rescam learn` that writes every output (with and without truth)."""

import json
import math

import arviz as az
import numpy as np
import pytest
from typer.testing import CliRunner

from rescam.cli import app
from rescam.scenes import simulate_experiment1
from rescam.scenes.io import dumps_scenes

runner = CliRunner()


@pytest.mark.parametrize("sub", ["simulate", "learn", "demo", "config", "segment", "lattice", "diagnose",
                                 "describe", "locate"])
def test_every_subcommand_has_help(sub):
    res = runner.invoke(app, [sub, "--help"])
    assert res.exit_code == 0 and "Usage" in res.output


def test_help_keeps_toml_table_names():
    # Rich markup would read "[experiment]" as a tag and print nothing in its place.
    res = runner.invoke(app, ["experiment", "--help"], terminal_width=200)
    assert res.exit_code == 0
    flat = " ".join(res.output.split())
    assert "[experiment]" in flat and "[[conditions]]" in flat and "[conditions x]" in flat


def good_file(tmp_path, j=3):
    path = tmp_path / "good.json"
    path.write_text(dumps_scenes(simulate_experiment1(j, seed=5, per_concept=3)))
    return path


def edited(tmp_path, edit):
    data = json.loads(good_file(tmp_path).read_text())
    edit(data)
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(data))
    return path


def _set(path, value):
    def edit(data):
        node = data
        for p in path[:-1]:
            node = node[p]
        if value is KeyError:
            del node[path[-1]]
        else:
            node[path[-1]] = value
    return edit


BAD_DATA = {
    "nan distance": (_set(["scenes", 2, "candidates", 1, "distance"], math.nan), "scenes[2].candidates[1].distance"),
    "negative distance": (_set(["scenes", 0, "candidates", 0, "distance"], -0.5), "scenes[0].candidates[0].distance"),
    "J=0": (_set(["scenes", 1, "candidates"], []), "scenes[1].candidates"),
    "ragged geometry": (_set(["scenes", 0, "candidates"], KeyError), "scenes[0]"),
    "missing transcript": (_set(["scenes", 3, "utterance"], {}), "scenes[3].utterance"),
    "wrong type": (_set(["scenes", 0, "candidates", 0, "angle"], "0.3"), "scenes[0].candidates[0].angle"),
    "candidates not a list": (_set(["scenes", 0, "candidates"], {"distance": 1.0}), "scenes[0].candidates"),
    "unknown key": (_set(["scenes", 0, "colour"], "red"), "scenes[0].colour"),
}


def ragged(data):
    scene = data["scenes"][0]
    del scene["candidates"]
    scene["geometry"] = {"robot": [0, 2], "trainer": [0, 1], "objects": [[0, 0], [1, 1]], "categories": [1]}


BAD_DATA["ragged geometry"] = (ragged, "scenes[0].geometry")

BAD_CONFIG = {
    "zero concentration": ("[priors.partition]\nalpha = 0.0\n", "priors.partition.alpha"),
    "negative concentration": ("[priors.words]\nbeta_R = -0.1\n", "priors.words.beta_R"),
    "unknown prior family": ('[priors.kappa]\nfamily = "weibull"\n', "priors.kappa.family"),
    "S_max < 1": ("[model]\ns_max = 0\n", "model.s_max"),
    "unknown key": ("[model]\nsmax = 3\n", "model.smax"),
}


def assert_one_line_error(res, field, out):
    assert res.exit_code == 2, res.output
    lines = [line for line in res.output.strip().splitlines() if line]
    assert len(lines) == 1 and lines[0].startswith("error: ") and field in lines[0], res.output
    assert not out.exists()


@pytest.mark.parametrize("case", sorted(BAD_DATA))
def test_bad_scene_file_is_one_line_naming_the_field_and_writes_nothing(tmp_path, case):
    edit, field = BAD_DATA[case]
    out = tmp_path / "run"
    res = runner.invoke(app, ["learn", "--data", str(edited(tmp_path, edit)), "--out", str(out)])
    assert_one_line_error(res, field, out)


@pytest.mark.parametrize("case", sorted(BAD_CONFIG))
def test_bad_config_is_one_line_naming_the_key_and_writes_nothing(tmp_path, case):
    text, field = BAD_CONFIG[case]
    cfg = tmp_path / "c.toml"
    cfg.write_text(text)
    out = tmp_path / "run"
    res = runner.invoke(app, ["learn", "--data", str(good_file(tmp_path)), "--out", str(out),
                              "--config", str(cfg)])
    assert_one_line_error(res, field, out)


def test_two_candidates_beyond_e_is_a_config_error(tmp_path):
    def far(data):
        for c in data["scenes"][4]["candidates"][:2]:
            c["distance"] = 7.0
    out = tmp_path / "run"
    res = runner.invoke(app, ["learn", "--data", str(edited(tmp_path, far)), "--out", str(out)])
    assert_one_line_error(res, "model.distractor_max_distance", out)


def test_simulate_rejects_zero_candidates(tmp_path):
    out = tmp_path / "x.json"
    res = runner.invoke(app, ["simulate", "--candidates", "0", "--out", str(out)])
    assert_one_line_error(res, "--candidates", out)


@pytest.mark.parametrize("value", ["0", "-1", "nan"])
def test_simulate_rejects_a_bad_distance_mean(tmp_path, value):
    out = tmp_path / "x.json"
    res = runner.invoke(app, ["simulate", "--distance-mean", value, "--out", str(out)])
    assert_one_line_error(res, "--distance-mean", out)


def test_simulate_distance_mean_moves_only_the_references(tmp_path):
    """Appendix B's data: references at N(10, 0.2^2) m, distractors still U(0.1, 5) m; without the
    option the file is Table 4's (the same as simulate_experiment1 with that seed)."""
    from rescam.scenes import load_scenes

    far, near = tmp_path / "d10.json", tmp_path / "d1.json"
    for path, extra in ((far, ["--distance-mean", "10"]), (near, [])):
        res = runner.invoke(app, ["simulate", "--seed", "5", "--out", str(path), *extra])
        assert res.exit_code == 0, res.output
    scenes = load_scenes(far).scenes
    refs = [sc.candidates[sc.truth.reference].distance for sc in scenes]
    others = [c.distance for sc in scenes for j, c in enumerate(sc.candidates) if j != sc.truth.reference]
    assert abs(np.mean(refs) - 10.0) < 0.1 and max(others) <= 5.0     # sd 0.2 / sqrt(76) = 0.023
    assert load_scenes(near).model_dump() == simulate_experiment1(3, 5).model_dump()


FAST = "[inference]\nnum_warmup = 15\nnum_samples = 15\nnum_chains = 2\n"


@pytest.fixture(scope="module")
def learned(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("learn")
    data = tmp / "exp1.json"
    assert runner.invoke(app, ["simulate", "--candidates", "3", "--seed", "2", "--out", str(data)]).exit_code == 0
    cfg = tmp / "fast.toml"
    cfg.write_text(FAST)
    res = runner.invoke(app, ["learn", "--data", str(data), "--out", str(tmp / "run"), "--config", str(cfg),
                              "--seed", "4"])
    assert res.exit_code == 0, res.output
    return tmp, res


def test_learn_writes_metrics_posterior_diagnostics_config_and_figure(learned):
    tmp, res = learned
    run = tmp / "run"
    m = json.loads((run / "metrics.json").read_text())
    for key in ("ari", "par", "reference_accuracy", "n_concepts", "location_words", "par_oracle"):
        assert key in m
    assert all(isinstance(w, str) for w in m["location_words"])
    idata = az.from_netcdf(run / "posterior.nc")
    assert {"mu", "lam", "nu", "kappa", "C", "pi", "z", "phi", "psi"} <= set(idata.posterior.data_vars)
    assert idata.posterior["C"].shape[:2] == (2, 15)
    diag = json.loads((run / "diagnostics.json").read_text())
    assert {"mu", "lam", "log_joint", "n_occupied"} <= set(diag)
    assert (run / "distributions.png").stat().st_size > 10_000
    assert "num_samples = 15" in (run / "config.toml").read_text()
    assert "ARI" in res.output and "distributions.png" in res.output


def test_learn_is_reproducible_with_the_same_seed(learned, tmp_path):
    tmp, _ = learned
    res = runner.invoke(app, ["learn", "--data", str(tmp / "exp1.json"), "--out", str(tmp_path / "again"),
                              "--config", str(tmp / "fast.toml"), "--seed", "4"])
    assert res.exit_code == 0
    a = json.loads((tmp / "run" / "metrics.json").read_text())
    b = json.loads((tmp_path / "again" / "metrics.json").read_text())
    for key in ("ari", "par", "mu", "mean_angles_deg", "kappa", "location_words"):
        assert a[key] == b[key]


def test_learn_without_truth_writes_everything_but_truth_metrics(learned, tmp_path):
    tmp, _ = learned
    data = json.loads((tmp / "exp1.json").read_text())
    data["meta"] = {}
    for scene in data["scenes"]:
        scene.pop("truth")
    path = tmp_path / "notruth.json"
    path.write_text(json.dumps(data))
    res = runner.invoke(app, ["learn", "--data", str(path), "--out", str(tmp_path / "run"), "--config",
                              str(tmp / "fast.toml")])
    assert res.exit_code == 0, res.output
    m = json.loads((tmp_path / "run" / "metrics.json").read_text())
    assert not {"ari", "par", "reference_accuracy"} & set(m)
    assert m["n_concepts"] >= 1 and len(m["location_words"]) == m["n_concepts"]
    assert (tmp_path / "run" / "posterior.nc").exists() and (tmp_path / "run" / "distributions.png").exists()


def test_diagnose_describe_locate_read_a_learned_run(learned):
    tmp, _ = learned
    run = tmp / "run"
    res = runner.invoke(app, ["diagnose", str(run)])
    assert res.exit_code == 0, res.output
    assert (run / "diagnostics" / "report.md").exists()
    res = runner.invoke(app, ["describe", str(run), "--x", "0", "--y", "-1", "--top", "1"])
    assert res.exit_code == 0, res.output
    assert res.output.split()[-1] == "migi"      # Table 4: migi is 180 deg, x' = (0, -1)
    res = runner.invoke(app, ["locate", str(run), "--word", "migi", "--grid", "80"])
    assert res.exit_code == 0, res.output
    assert (run / "locate_migi.png").exists()
    res = runner.invoke(app, ["locate", str(run), "--word", "nonsense"])
    assert res.exit_code == 2 and "nonsense" in res.output


def test_demo_runs_the_same_job_as_simulate_then_learn(tmp_path):
    """`rescam demo` (the README's main job; TRUEWORDS here, to keep it short) writes the same
    scene file and metrics as `rescam simulate` followed by `rescam learn` with the same seed. The
    demo once called the two Typer commands as functions, and each parameter it left out arrived
    as Typer's OptionInfo: a crash for --distance-mean, and the ReSCAM+O model for --objects
    (truthy). It now calls their plain functions; this test catches either kind of drift."""
    res = runner.invoke(app, ["demo", "--method", "truewords", "--out", str(tmp_path / "demo"), "--seed", "3"])
    assert res.exit_code == 0, res.output
    data = tmp_path / "by_hand.json"
    assert runner.invoke(app, ["simulate", "--experiment", "1", "--candidates", "3", "--seed", "3",
                               "--out", str(data)]).exit_code == 0
    assert data.read_text() == (tmp_path / "demo" / "experiment1.json").read_text()
    res = runner.invoke(app, ["learn", "--data", str(data), "--method", "truewords", "--seed", "3",
                              "--out", str(tmp_path / "by_hand")])
    assert res.exit_code == 0, res.output
    demo, by_hand = (json.loads((tmp_path / d / "metrics.json").read_text())
                     for d in ("demo/truewords", "by_hand"))
    assert "object_words" not in demo                      # the ReSCAM model, not ReSCAM+O
    for key in ("ari", "par", "reference_accuracy", "n_concepts", "location_words"):
        assert demo[key] == by_hand[key], key
