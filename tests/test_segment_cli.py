"""`rescam segment` end to end: simulated lattices, 1-best text, lattice files named by scenes, errors."""

from __future__ import annotations

import json

import numpy as np
import pytest
from typer.testing import CliRunner

from rescam.cli import app
from rescam.lexicon.recognizer import SimulatedRecognizer
from rescam.lexicon.phonemes import romaji_to_phonemes
from rescam.lexicon.slf import write_slf
from rescam.scenes import save_scenes, simulate_experiment1

runner = CliRunner()


@pytest.fixture(scope="module")
def scene_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("seg") / "exp1.json"
    save_scenes(simulate_experiment1(3, 11, per_concept=3), path)     # 12 scenes: quick
    return path


def _run(*args):
    return runner.invoke(app, ["segment", *map(str, args), "--no-progress"])


def test_segment_writes_lists_as_text_and_arrays(scene_file, tmp_path):
    out = tmp_path / "lists"
    res = _run("--data", scene_file, "--out", out, "--lists", 3, "--sweeps", 3)
    assert res.exit_code == 0, res.output
    lines = (out / "list_00.txt").read_text().splitlines()
    assert len(lines) == 12 and all(line.split() for line in lines)
    arr = np.load(out / "lists.npz")
    assert arr["words"].shape[:2] == (3, 12)
    vocab = list(arr["vocab"])
    # the arrays spell the text files exactly
    for k in range(3):
        text = (out / f"list_{k:02d}.txt").read_text().splitlines()
        for n in range(12):
            ids = arr["words"][k, n][arr["mask"][k, n]]
            assert " ".join(vocab[i] for i in ids) == text[n]
    summary = json.loads((out / "segmentation.json").read_text())
    assert summary["lists"] == 3 and summary["sweeps"] == 3 and summary["input"] == "lattices"
    assert (out / "config.toml").exists()


def test_same_seed_same_lists_and_lists_differ(scene_file, tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    for d in (a, b):
        assert _run("--data", scene_file, "--out", d, "--lists", 2, "--sweeps", 2, "--seed", 5).exit_code == 0
    assert (a / "list_00.txt").read_text() == (b / "list_00.txt").read_text()
    assert (a / "list_01.txt").read_text() == (b / "list_01.txt").read_text()
    # independent chains: the two lists of one run are not copies of each other
    assert (a / "list_00.txt").read_text() != (a / "list_01.txt").read_text()


def test_text_input_keeps_the_phonemes(scene_file, tmp_path):
    out = tmp_path / "text"
    res = _run("--data", scene_file, "--out", out, "--lists", 2, "--sweeps", 3, "--text")
    assert res.exit_code == 0, res.output
    scenes = json.loads(scene_file.read_text())["scenes"]
    for line, sc in zip((out / "list_00.txt").read_text().splitlines(), scenes):
        # 1-best text: segmentation only inserts spaces
        assert line.replace(" ", "") == sc["utterance"]["transcript"].replace(" ", "")


def _scenes_with_lattices(scene_file, tmp_path, mutate=None):
    data = json.loads(scene_file.read_text())
    rec = SimulatedRecognizer(per=0.1)
    for i, sc in enumerate(data["scenes"]):
        ph = tuple(p for w in sc["utterance"]["transcript"].split() for p in romaji_to_phonemes(w))
        lat = rec.lattice(ph, seed=i, name=sc["id"])
        text = write_slf(lat)
        if mutate is not None and i == 2:
            text = mutate(text)
        (tmp_path / f"{sc['id']}.slf").write_text(text)
        sc["utterance"] = {"lattice": f"{sc['id']}.slf"}
    path = tmp_path / "with_lattices.json"
    path.write_text(json.dumps(data))
    return path


def test_scenes_naming_slf_files_are_read(scene_file, tmp_path):
    path = _scenes_with_lattices(scene_file, tmp_path)
    out = tmp_path / "out"
    res = _run("--data", path, "--out", out, "--lists", 2, "--sweeps", 2)
    assert res.exit_code == 0, res.output
    assert len((out / "list_00.txt").read_text().splitlines()) == 12


def test_unknown_phoneme_in_a_lattice_file_names_file_and_label(scene_file, tmp_path):
    path = _scenes_with_lattices(scene_file, tmp_path, mutate=lambda t: t.replace("W=a\t", "W=xq\t", 1))
    res = _run("--data", path, "--out", tmp_path / "out", "--lists", 2, "--sweeps", 2)
    assert res.exit_code == 2
    assert "s002" in res.output and "'xq'" in res.output
    assert not (tmp_path / "out").exists()


def test_missing_lattice_file_is_a_clear_error(scene_file, tmp_path):
    path = _scenes_with_lattices(scene_file, tmp_path)
    (tmp_path / "s003.slf").unlink()
    res = _run("--data", path, "--out", tmp_path / "out", "--lists", 2, "--sweeps", 2)
    assert res.exit_code == 2 and "s003" in res.output and "not found" in res.output


def test_empty_utterance_is_rejected(scene_file, tmp_path):
    data = json.loads(scene_file.read_text())
    data["scenes"][4]["utterance"]["transcript"] = "   "
    path = tmp_path / "empty.json"
    path.write_text(json.dumps(data))
    res = _run("--data", path, "--out", tmp_path / "out", "--lists", 2, "--sweeps", 2)
    assert res.exit_code == 2 and "scenes[4].utterance.transcript" in res.output


def test_negative_per_in_config_names_the_key(scene_file, tmp_path):
    cfg = tmp_path / "bad.toml"
    cfg.write_text("[recognizer]\nper = -0.1\n")
    res = _run("--data", scene_file, "--out", tmp_path / "out", "--config", cfg)
    assert res.exit_code == 2 and "recognizer.per" in res.output


def test_another_languages_phoneme_set_from_config(tmp_path):
    """The inventory is data: CMU English phones segment as units, words spelled with '_'."""
    from rescam.config import load_config
    from rescam.lexicon.phonemes import load_phoneme_set
    from rescam.lexicon.pipeline import make_segmenter, text_units

    cfg = load_config(None, {"segmentation.units": "phoneme", "segmentation.phoneme_set": "english_cmu",
                             "segmentation.sweeps": 5})
    pset = load_phoneme_set("english_cmu")
    text = ["G OW F AO R W ER D", "G OW B AE K", "T ER N L EH F T", "G OW L EH F T"] * 3
    units = text_units(text, "phoneme", pset)
    assert units[0] == ("G", "OW", "F", "AO", "R", "W", "ER", "D")
    seg = make_segmenter(cfg, units="phoneme", lists=2, seed=0)
    seg.set_text(units)
    seg.run()
    for utt, t in zip(seg.lists().words[0], text):
        assert "_".join(utt).replace("_", " ") == t    # segmentation only groups the phones


def test_unknown_phoneme_set_names_the_key(tmp_path):
    from rescam.config import ConfigError, load_config

    with pytest.raises(ConfigError, match="segmentation.phoneme_set"):
        load_config(None, {"segmentation.phoneme_set": "klingon"})
