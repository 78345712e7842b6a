"""Lattice files: HTK SLF, OpenFst text, fuzzing, real PocketSphinx lattices and the CLI."""

import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from typer.testing import CliRunner

from rescam.cli import app
from rescam.lexicon.lattice import EPS, Lattice, LatticeError
from rescam.lexicon.openfst import read_fst_text, read_symbols, write_fst_text
from rescam.lexicon.slf import SENTENCE_MARKERS, read_slf, read_slf_with_header, write_slf

DATA = Path(__file__).parent / "data"
PS_SLF = DATA / "pocketsphinx_go_forward_ten_meters.slf"
PS_RAW = DATA / "go_forward_ten_meters.raw"
PS_GRAMMAR = DATA / "robot_commands.gram"
SETTINGS = settings(max_examples=100, deadline=None, suppress_health_check=[HealthCheck.too_slow])

# An HTK-book style forward lattice: words on nodes (the word ending there), scores on links.
HTK_NODES = """VERSION=1.0
UTTERANCE=utt1
lmscale=20.00 wdpenalty=-30.00
N=5 L=6
I=0 t=0.00 W=!NULL
I=1 t=0.20 W=<s>
I=2 t=0.50 W=mae
I=3 t=0.55 W=migi
I=4 t=0.90 W=</s>
J=0 S=0 E=1 a=-10.0 l=0.0
J=1 S=1 E=2 a=-100.0 l=-2.0
J=2 S=1 E=3 a=-110.0 l=-1.5
J=3 S=2 E=4 a=-50.0 l=-0.5
J=4 S=3 E=4 a=-45.0 l=-0.5
J=5 S=0 E=4 a=-400.0 l=-9.0
"""


def test_slf_words_on_nodes_and_header():
    lat, h = read_slf_with_header(HTK_NODES)
    assert (h.version, h.utterance, h.lmscale, h.wdpenalty, h.n_nodes, h.n_links) == \
        ("1.0", "utt1", 20.0, -30.0, 5, 6)
    assert h.base == math.e and h.node_words == "end"
    assert lat.name == "utt1" and lat.start == 0 and lat.end == 4
    assert lat.labels == ("<s>", "mae", "migi", "</s>", "</s>", "</s>")
    np.testing.assert_allclose(lat.times, [0.0, 0.2, 0.5, 0.55, 0.9])
    assert lat.nbest(2) == [(("<s>", "mae", "</s>"), pytest.approx(-162.5)),
                            (("<s>", "migi", "</s>"), pytest.approx(-167.0))]
    dropped = read_slf(HTK_NODES, drop=SENTENCE_MARKERS)
    assert dropped.nbest(3)[0][0] == ("mae",) and dropped.nbest(3)[2][0] == ()


def test_slf_words_on_links_long_names_quotes_and_start_convention():
    text = ('VERSION=1.0\nNODES=3 LINKS=3\nI=0\nI=1\nI=2\n'
            'J=0 START=0 END=1 WORD="ice cream" acoustic=-1.5\n'
            "J=1 S=1 E=2 W=it's a=-0.5 language=-0.25\n"
            "J=2 S=0 E=2 W=!NULL a=-9\n")
    lat = read_slf(text)
    assert lat.labels == ("ice cream", "it's", EPS)
    assert list(lat.ac) == [-1.5, -0.5, -9.0] and list(lat.lm) == [0.0, -0.25, 0.0]
    back = "N=3 L=2\nI=0 W=go\nI=1 W=left\nI=2 W=</s>\nJ=0 S=0 E=1\nJ=1 S=1 E=2\n"
    assert read_slf(back, node_words="start").labels == ("go", "left")
    assert read_slf(back).labels == ("left", "</s>")
    assert read_slf("dir=b\n" + back).labels == ("go", "left")


@pytest.mark.parametrize("base,a,expected", [
    ("10", -2.0, -2.0 * math.log(10)), ("2.718281828459045", -2.0, -2.0), ("0", 0.25, math.log(0.25)),
])
def test_slf_log_base(base, a, expected):
    lat = read_slf(f"base={base}\nN=2 L=1\nI=0\nI=1\nJ=0 S=0 E=1 W=x a={a} l={a}\n")
    assert lat.ac[0] == pytest.approx(expected) and lat.lm[0] == pytest.approx(expected)


def test_slf_several_finals_get_a_super_final_and_start_is_found():
    text = "N=4 L=3\nI=0 t=0\nI=1 t=1\nI=2 t=2\nI=3 t=3\nJ=0 S=0 E=1 W=a\nJ=1 S=0 E=2 W=b\nJ=2 S=2 E=3 W=c\n"
    lat = read_slf(text)
    assert lat.n_nodes == 5 and lat.start == 0 and lat.end == 4
    assert sorted(lat.nbest(5)) == sorted([(("a",), 0.0), (("b", "c"), 0.0)])
    assert lat.times[4] == 3.0


def _bad(text, name="bad.slf"):
    with pytest.raises(LatticeError) as info:
        read_slf(text, name=name)
    msg = str(info.value)
    assert "\n" not in msg
    return msg


GOOD = "N=3 L=2\nI=0\nI=1\nI=2\nJ=0 S=0 E=1 W=a a=-1\nJ=1 S=1 E=2 W=b a=-2\n"


@pytest.mark.parametrize("line,replacement,expect", [
    (5, "J=0 S=0 E=1 W=a a=minus", "bad.slf:5: field a='minus' is not a number"),
    (5, "J=0 S=0 E=1 W=a a=nan", "bad.slf:5: field a='nan' is not a finite number"),
    (5, "J=0 S=0 E=1 W=a a=-1 junk", "bad.slf:5: bad field 'junk'"),
    (6, "J=1 S=1 E=7 W=b", "bad.slf:6: link J=1 field E=7 refers to an undefined node"),
    (1, "N=4 L=2", "bad.slf:1: N=4 but the file defines 3 nodes"),
    (1, "N=3 L=3", "bad.slf:1: L=3 but the file defines 2 links"),
    (4, "I=1", "bad.slf:4: node I=1 defined twice"),
    (6, "J=1 S=1 E=1x W=b", "bad.slf:6: field E='1x' is not an integer"),
    (6, "J=1 S=1 W=b", "bad.slf:6: link J=1 has no E= field"),
    (6, "J=0 S=1 E=2 W=b", "bad.slf:6: link J=0 defined twice"),
    (6, "VERSION=1.0", "bad.slf:6: header field 'VERSION' after"),
    (2, "I=0 t=inf", "bad.slf:2: field t='inf' is not a finite number"),
])
def test_slf_errors_have_file_and_line(line, replacement, expect):
    lines = GOOD.splitlines()
    lines[line - 1] = replacement
    assert _bad("\n".join(lines) + "\n").startswith(expect)


def test_slf_structural_errors():
    cyc = "start=0 end=2\nN=3 L=3\nI=0\nI=1\nI=2\nJ=0 S=0 E=1\nJ=1 S=1 E=2\nJ=2 S=2 E=1\n"
    assert _bad(cyc).startswith("bad.slf:7: arcs form a cycle")
    nopath = "start=0 end=2\nN=3 L=1\nI=0\nI=1\nI=2\nJ=0 S=0 E=1\n"
    assert _bad(nopath).startswith("bad.slf:2: no path from start node 0 to end node 2")
    assert _bad("base=0\nN=2 L=1\nJ=0 S=0 E=1 a=0\n").startswith("bad.slf:3: score 0.0 is not a positive")
    assert _bad("base=1\nN=2 L=1\nJ=0 S=0 E=1 a=0\n").startswith("bad.slf:1: base=1.0 is not a valid")
    assert _bad("N=99999999999 L=0\n").startswith("bad.slf:1: field N=99999999999 is out of range")
    assert _bad("SUBLAT=x\n").startswith("bad.slf:1: sub-lattices")


def test_slf_error_names_the_path(tmp_path):
    f = tmp_path / "x.lat"
    f.write_text("N=2 L=1\nJ=0 S=0 E=5\n")
    with pytest.raises(LatticeError, match=rf"^{f}:2: link J=0 field E=5"):
        read_slf(f)
    f.write_bytes(b"N=2 L=1\n\xff\xfe\n")
    with pytest.raises(LatticeError, match=rf"^{f}:2: not UTF-8"):
        read_slf(f)


# ------------------------------------------------------------------ random lattices round-trip
LABELS = st.sampled_from(["a", "mae", "it's", "<s>", "</s>", EPS, "x=y", "#w"])
SLF_LABELS = st.one_of(LABELS, st.sampled_from(["ice cream", '"q"', "'q'", "back\\slash", ""]))


@st.composite
def lattices(draw, labels=LABELS, with_times=True):
    n = draw(st.integers(1, 7))
    pairs = [(i, i + 1) for i in range(n - 1)]
    extra = draw(st.lists(st.tuples(st.integers(0, n - 1), st.integers(0, n - 1)), max_size=8))
    pairs += [(min(a, b), max(a, b)) for a, b in extra if a != b]
    k = len(pairs)
    score = st.one_of(st.floats(-1e4, 1e4, allow_nan=False), st.sampled_from([0.0, -0.0, 1e-300, -5e-324]))
    perm = draw(st.permutations(range(n)))
    times = None
    if with_times and draw(st.booleans()):
        times = draw(st.lists(st.one_of(st.floats(0, 100), st.just(math.nan)), min_size=n, max_size=n))
    return Lattice(n_nodes=n, src=[perm[a] for a, _ in pairs], dst=[perm[b] for _, b in pairs],
                   labels=draw(st.lists(labels, min_size=k, max_size=k)),
                   ac=draw(st.lists(score, min_size=k, max_size=k)),
                   lm=draw(st.lists(score, min_size=k, max_size=k)),
                   start=perm[0], end=perm[n - 1], times=times, name=draw(st.sampled_from(["u1", "utt 2"])))


@SETTINGS
@given(lattices(labels=SLF_LABELS))
def test_slf_round_trip_is_lossless(lat):
    back = read_slf(write_slf(lat))
    assert back.labels == lat.labels and back.name == lat.name
    assert (back.n_nodes, back.start, back.end) == (lat.n_nodes, lat.start, lat.end)
    assert list(back.src) == list(lat.src) and list(back.dst) == list(lat.dst)
    assert list(back.ac) == list(lat.ac) and list(back.lm) == list(lat.lm)    # exact, not approx
    if lat.times is None or np.isnan(lat.times).all():
        assert back.times is None
    else:
        np.testing.assert_array_equal(back.times, lat.times)


def _arcs(lat):
    return sorted(zip(lat.src.tolist(), lat.dst.tolist(), lat.labels, lat.scores().tolist()))


@SETTINGS
@given(lattices(with_times=False))
def test_fst_round_trip_keeps_total_scores(lat):
    back = read_fst_text(write_fst_text(lat))
    assert (back.start, back.end) == (lat.start, lat.end)
    assert back.n_nodes <= lat.n_nodes             # trailing states without arcs are not stored
    assert _arcs(back) == _arcs(lat)
    assert not back.lm.any()


def test_writers_refuse_labels_they_cannot_store():
    with pytest.raises(LatticeError, match="cannot be written to SLF"):
        write_slf(Lattice.linear(["!NULL"]))
    for bad in ("a b", "0", ""):
        with pytest.raises(LatticeError, match="OpenFst"):
            write_fst_text(Lattice.linear([bad]))


def test_write_to_path(tmp_path):
    lat = Lattice.linear(["m", "a"], ac=[-1.0, -2.0])
    text = write_slf(lat, tmp_path / "l.slf")
    assert (tmp_path / "l.slf").read_text() == text
    assert read_slf(tmp_path / "l.slf").nbest(1) == lat.nbest(1)
    write_fst_text(lat, tmp_path / "l.fst")
    assert read_fst_text(tmp_path / "l.fst").nbest(1) == lat.nbest(1)


# ------------------------------------------------------------------ garbled text
def _mutate(text: str, data) -> str:
    lines = text.splitlines()
    for _ in range(data.draw(st.integers(1, 4))):
        i = data.draw(st.integers(0, len(lines) - 1))
        op = data.draw(st.sampled_from(["delete", "dup", "chars", "replace", "swap", "number"]))
        line = lines[i]
        if op == "delete":
            del lines[i]
        elif op == "dup":
            lines.insert(i, line)
        elif op == "swap":
            j = data.draw(st.integers(0, len(lines) - 1))
            lines[i], lines[j] = lines[j], lines[i]
        elif op == "chars" and line:
            p = data.draw(st.integers(0, len(line)))
            junk = data.draw(st.text(st.sampled_from('=" \'\t\\#.-+eE0129xJISNLWa!\x00é'), max_size=4))
            cut = data.draw(st.integers(0, 3))
            lines[i] = line[:p] + junk + line[p + cut:]
        elif op == "number":
            num = data.draw(st.sampled_from(["-1", "nan", "inf", "1e999", "99999999999999999999",
                                             "0", "3", "", "1.5", "-0"]))
            lines[i] = line.rsplit("=", 1)[0] + "=" + num if "=" in line else num
        else:
            lines[i] = data.draw(st.text(max_size=20))
        if not lines:
            lines = [""]
    return "\n".join(lines) + "\n"


@SETTINGS
@given(st.data())
def test_garbled_slf_parses_or_raises_lattice_error(data):
    base = data.draw(st.sampled_from([GOOD, HTK_NODES, PS_SLF.read_text(), write_slf(
        Lattice.linear(["a", EPS, "b"], ac=[-1.0, 0.0, -2.0]))]))
    text = _mutate(base, data)
    try:
        read_slf(text, name="g.slf")
    except LatticeError as err:
        assert str(err).startswith("g.slf:") and "\n" not in str(err)


@SETTINGS
@given(st.data())
def test_garbled_fst_parses_or_raises_lattice_error(data):
    base = write_fst_text(Lattice(n_nodes=4, src=[0, 0, 1, 2], dst=[1, 2, 3, 3], labels=["a", EPS, "b", "c"],
                                  ac=[-1.0, -0.5, -2.0, -0.25]))
    text = _mutate(base + "3 0.5\n", data)
    try:
        read_fst_text(text, name="g.fst")
    except LatticeError as err:
        assert str(err).startswith("g.fst:") and "\n" not in str(err)


@SETTINGS
@given(st.text(max_size=200))
def test_random_text_parses_or_raises_lattice_error(text):
    for reader in (read_slf, read_fst_text):
        try:
            reader(text + "\n", name="r")
        except LatticeError as err:
            assert str(err).startswith("r:")


# ------------------------------------------------------------------ OpenFst specifics
def test_fst_symbols_integers_epsilon_and_final_weights(tmp_path):
    syms = tmp_path / "words.syms"
    syms.write_text("<eps> 0\nmae 1\nmigi 2\n")
    assert read_symbols(syms) == {0: "<eps>", 1: "mae", 2: "migi"}
    text = "0 1 1 1 0.5\n0 2 2 2 1.5\n1 3 0 0\n2 3 1 1 0.25\n3 0.1\n2 2.0\n"
    lat = read_fst_text(text, symbols=syms)
    assert lat.start == 0 and lat.end == 4 and lat.n_nodes == 5        # super-final
    dist = {labels: s for labels, s in lat.nbest(5)}
    assert dist[("mae",)] == pytest.approx(-0.6)
    assert dist[("migi",)] == pytest.approx(-3.5)
    assert dist[("migi", "mae")] == pytest.approx(-1.85)
    raw = read_fst_text(text)                          # no table: integer labels stay strings
    assert set(raw.labels) == {"1", "2", EPS}


def test_fst_acceptor_and_input_side():
    lat = read_fst_text("0 1 go -0.0\n1 2 <eps>\n2\n")
    assert lat.labels == ("go", EPS) and lat.end == 2
    tr = read_fst_text("0 1 g go 1.0\n1\n", label_side="input")
    assert tr.labels == ("g",) and tr.ac[0] == -1.0


@pytest.mark.parametrize("text,expect", [
    ("0 1 a a x\n1\n", "f:1: weight 'x' is not a number"),
    ("0 1 a a\n1 2 b b nan\n2\n", "f:2: weight 'nan' is not finite"),
    ("0 1 a a 1\n1 2 b b Infinity\n2\n", "f:2: weight 'Infinity' is not finite"),
    ("0 1 a a\n", "f:1: no final state"),
    ("0 1 a a\n1\n1\n", "f:3: state 1 is made final twice"),
    ("0 -1 a a\n1\n", "f:1: state '-1' is not a non-negative"),
    ("0 1 a a 1 2\n1\n", "f:1: 6 fields"),
    ("0 1 a\n0 1 a a 1\n1\n", "f:2: 5 fields; an acceptor line"),
    ("0 1 a a\n1 0 b b\n1\n", "f:1: arcs form a cycle"),
    ("0 1 a a\n2\n", "f:1: no path from start node 0 to end node 2"),
    ("", "f:1: no arcs and no final states"),
])
def test_fst_errors_have_file_and_line(text, expect):
    with pytest.raises(LatticeError) as info:
        read_fst_text(text + "\n", name="f")
    assert str(info.value).startswith(expect)


def test_fst_symbol_errors(tmp_path):
    with pytest.raises(LatticeError, match="f:1: label 7 is not in the symbol table"):
        read_fst_text("0 1 7 7\n1\n", name="f", symbols={1: "a"})
    with pytest.raises(LatticeError, match="s:2: expected 'symbol id'"):
        read_symbols("a 1\nb\n", name="s")


# ------------------------------------------------------------------ PocketSphinx
def test_committed_pocketsphinx_lattice_reads_like_the_utterance():
    lat, header = read_slf_with_header(PS_SLF)
    assert header.node_words == "start"            # PocketSphinx puts the starting word on a node
    assert lat.times is not None and lat.times[lat.start] == 0.0
    best = lat.nbest(5)
    assert best[0][0] == ("go", "forward", "ten", "meters")
    assert all(labels[:2] == ("go", "forward") and labels[-1] == "meters" for labels, _ in best)
    eps_free = lat.remove_epsilons()
    assert EPS not in eps_free.labels
    assert eps_free.nbest(1)[0][0] == ("go", "forward", "ten", "meters")
    assert eps_free.nbest(1)[0][1] == pytest.approx(best[0][1])
    assert eps_free.log_total() == pytest.approx(lat.log_total())


def test_live_pocketsphinx_decode_writes_a_readable_slf(tmp_path):
    # pocketsphinx is a declared dev dependency: a missing module must fail, not skip
    import pocketsphinx

    decoder = pocketsphinx.Decoder(jsgf=str(PS_GRAMMAR), loglevel="FATAL")
    decoder.start_utt()
    decoder.process_raw(PS_RAW.read_bytes(), full_utt=True)
    decoder.end_utt()
    out = tmp_path / "live.slf"
    decoder.get_lattice().write_htk(str(out))
    lat = read_slf(out, drop=SENTENCE_MARKERS)
    words = lat.remove_epsilons().nbest(1)[0][0]
    assert words == tuple(decoder.hyp().hypstr.split())
    assert words[:2] == ("go", "forward") and words[-1] == "meters"


# ------------------------------------------------------------------ CLI
def test_cli_lattice_prints_nbest(tmp_path):
    runner = CliRunner()
    res = runner.invoke(app, ["lattice", str(PS_SLF), "--n", "2"])
    assert res.exit_code == 0, res.output
    lines = res.output.splitlines()
    assert len(lines) == 2 and lines[0].split()[0] == "1" and lines[0].endswith("go forward ten meters")
    fst = tmp_path / "l.fst"
    write_fst_text(read_slf(PS_SLF), fst)
    res = runner.invoke(app, ["lattice", str(fst), "--n", "1", "--acoustic-scale", "0.5"])
    assert res.exit_code == 0 and res.output.split()[2:] == ["go", "forward", "ten", "meters"]
    assert float(res.output.split()[1]) == pytest.approx(0.5 * read_slf(PS_SLF).nbest(1)[0][1], abs=1e-3)
    other = tmp_path / "l.data"
    other.write_text(write_slf(read_slf(PS_SLF)))
    res = runner.invoke(app, ["lattice", str(other), "--format", "slf", "--lm-scale", "2"])
    assert res.exit_code == 0 and "go forward ten meters" in res.output


def test_cli_lattice_errors(tmp_path):
    runner = CliRunner()
    bad = tmp_path / "bad.slf"
    bad.write_text("N=2 L=1\nI=0\nI=1\nJ=0 S=0 E=1 a=oops\n")
    res = runner.invoke(app, ["lattice", str(bad)])
    assert res.exit_code == 2
    assert res.output.strip() == f"error: {bad}:4: field a='oops' is not a number"
    res = runner.invoke(app, ["lattice", str(tmp_path / "x.weird")])
    assert res.exit_code == 2 and "cannot tell the format" in res.output
    res = runner.invoke(app, ["lattice", str(bad), "--format", "xml"])
    assert res.exit_code == 2 and "--format" in res.output
    res = runner.invoke(app, ["lattice", str(tmp_path / "missing.slf")])
    assert res.exit_code == 2 and res.output.startswith("error: ")
