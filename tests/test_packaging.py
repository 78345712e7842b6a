"""The built wheel: one `rescam` namespace, the lexicon's data files inside it, no packaging warning.

Built the way pip builds a non-editable copy from pyproject.toml (without build isolation: the dev
extra brings setuptools >= 77, and an isolated build would download it again), so a file
missing from `packages` / `package-data` fails here although the editable install in the test venv
would still find it in the source tree."""
import pathlib
import subprocess
import sys
import zipfile

ROOT = pathlib.Path(__file__).resolve().parents[1]


def test_wheel_ships_one_namespace_and_the_lexicon_data(tmp_path):
    proc = subprocess.run([sys.executable, "-m", "pip", "wheel", "-v", "--no-deps", "--no-build-isolation", "-w", str(tmp_path), str(ROOT)],
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-2000:]
    # setuptools warns (and may stop shipping it) when a folder with files is importable but unlisted
    assert "absent from the `packages` configuration" not in proc.stdout + proc.stderr
    (wheel,) = tmp_path.glob("rescam-*.whl")
    names = zipfile.ZipFile(wheel).namelist()
    tops = {n.split("/")[0] for n in names if not n.startswith("rescam-")}
    assert tops == {"rescam"}, tops                       # no bare `models`, `inference`, ...
    for sub in ("models", "inference", "lexicon", "scenes", "evaluation"):
        assert f"rescam/{sub}/__init__.py" in names, sub
    data = {pathlib.PurePosixPath(n).name for n in names if n.startswith("rescam/lexicon/data/")}
    shipped = {p.name for p in (ROOT / "lexicon" / "data").glob("*.toml")}
    assert shipped and data == shipped
