"""rescam.machine: the machine record of every trial row, and the report's summary of it."""

from __future__ import annotations

import subprocess
import tempfile
from pathlib import Path

import pandas as pd

from rescam.evaluation.report import machines_summary
from rescam.machine import _cpuinfo, machine_info, machine_label, source_commit

X86 = """processor\t: 0
vendor_id\t: AuthenticAMD
model name\t: AMD EPYC 7B13
flags\t\t: fpu sse sse2 ssse3 sse4_1 sse4_2 fma avx avx2 sha_ni

processor\t: 1
model name\t: ignored, only the first processor counts
flags\t\t: avx512f
"""
ARM = """processor\t: 0
Features\t: fp asimd evtstrm aes crc32
CPU implementer\t: 0x41
"""


def test_cpuinfo_reads_the_first_processors_model_and_flags():
    model, flags = _cpuinfo(X86)
    assert model == "AMD EPYC 7B13"
    assert {"avx2", "fma", "sse4_2"} <= flags and "avx512f" not in flags
    assert _cpuinfo(ARM) == ("", {"fp", "asimd", "evtstrm", "aes", "crc32"})


def test_machine_info_lists_the_vector_extensions_widest_first(tmp_path):
    path = tmp_path / "cpuinfo"
    path.write_text(X86)
    info = machine_info(path)
    assert info["cpu"] == "AMD EPYC 7B13"
    assert info["vector"] == ["avx2", "fma", "avx", "sse4_2"]      # no avx512f on processor 0
    assert info["jax"] and info["numpy"] and info["python"].count(".") == 2
    assert machine_label(info).startswith("AMD EPYC 7B13 (avx2 fma avx sse4_2), ")
    info["vector"].append("changed")                        # a row's copy, not the cached record
    assert machine_info(path)["vector"] == ["avx2", "fma", "avx", "sse4_2"]


def test_source_commit_names_the_checkout_and_none_outside_one(tmp_path):
    commit = source_commit()            # the tests run from the repository's checkout
    assert commit is not None and all(c in "0123456789abcdef" for c in commit.split("+")[0])
    assert len(commit.split("+")[0]) == 12 and commit.split("+")[1:] in ([], ["modified"])
    assert source_commit(tmp_path) is None
    repo = Path(__file__).parent.parent
    with tempfile.TemporaryDirectory(dir=repo) as inside:                  # in the checkout, untracked
        (Path(inside) / "machine.py").write_text("")
        assert source_commit(inside) is None


def test_machine_info_without_cpuinfo_still_names_a_cpu(tmp_path):
    info = machine_info(tmp_path / "absent")
    assert info["cpu"] and info["vector"] == []
    assert "(extensions unknown)" in machine_label(info)


def test_report_counts_rows_per_machine_and_old_rows_as_not_recorded(tmp_path):
    a = {"cpu": "CPU A", "vector": ["avx512f", "avx2"], "cores": 2, "jax": "0.10.2", "numba": "0.68.1"}
    b = dict(a, cpu="CPU B", vector=["avx2"], source="0123456789ab+modified")
    df = pd.DataFrame({"machine": [a, a, b, None]})
    assert machines_summary(df) == ("CPU A (avx512f avx2), 2 cores; jax 0.10.2, numba 0.68.1: 2 rows; "
                                    "CPU B (avx2), 2 cores; jax 0.10.2, numba 0.68.1; source 0123456789ab+modified: 1 row; not recorded: 1 row")
    assert machines_summary(pd.DataFrame({"ari": [0.5]})) == "not recorded: 1 row"


def test_source_commit_marks_changed_python_files_only(tmp_path):
    """'+modified' for a changed tracked .py file anywhere in the checkout, also outside the
    package's own folder (rescam/ beside inference/, lexicon/, ...); a changed result file
    (progress.json, written beside the code by a running grid) leaves the commit clean."""
    def git(*args):
        subprocess.run(["git", "-C", str(tmp_path), "-c", "user.name=t", "-c", "user.email=t@t", *args],
                       check=True, capture_output=True)
    for name in ("pkg/code.py", "other/kernel.py"):
        (tmp_path / name).parent.mkdir()
        (tmp_path / name).write_text("x = 1\n")
    (tmp_path / "progress.json").write_text("{}\n")
    git("init", "-q")
    git("add", ".")
    git("commit", "-q", "-m", "c")
    pkg = tmp_path / "pkg"
    clean = source_commit(pkg)
    assert clean is not None and "+" not in clean
    (tmp_path / "progress.json").write_text('{"done": 1}\n')
    assert source_commit(pkg) == clean
    (tmp_path / "other/kernel.py").write_text("x = 2\n")
    assert source_commit(pkg) == clean + "+modified"
