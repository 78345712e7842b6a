"""The built wheel: one `rescam` namespace, the lexicon's data files inside it, no packaging warning.

Built the way pip builds a non-editable copy from pyproject.toml (without build isolation: the dev
extra brings setuptools >= 77, and an isolated build would download it again), so a file
missing from `packages` / `package-data` fails here although the editable install in the test venv
would still find it in the source tree. It builds a copy of the sources in a temporary folder:
setuptools writes build/ where it builds, and a stale build/lib left by an earlier build would be
packed into the wheel too (a removed data file would still be shipped)."""
import pathlib
import shutil
import subprocess
import sys
import tomllib
import zipfile

ROOT = pathlib.Path(__file__).resolve().parents[1]
PACKAGE_DIR = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]["package-dir"]


def test_wheel_ships_one_namespace_and_the_lexicon_data(tmp_path):
    src, out = tmp_path / "src", tmp_path / "wheel"
    for name in set(PACKAGE_DIR.values()):               # the folders pyproject.toml maps into rescam
        shutil.copytree(ROOT / name, src / name, ignore=shutil.ignore_patterns("__pycache__"))
    for name in ("pyproject.toml", "README.md"):
        shutil.copy(ROOT / name, src / name)
    proc = subprocess.run([sys.executable, "-m", "pip", "wheel", "-v", "--no-deps", "--no-build-isolation",
                           "-w", str(out), str(src)], capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-2000:]
    # setuptools warns (and may stop shipping it) when a folder with files is importable but unlisted
    assert "absent from the `packages` configuration" not in proc.stdout + proc.stderr
    (wheel,) = out.glob("rescam-*.whl")
    names = zipfile.ZipFile(wheel).namelist()
    tops = {n.split("/")[0] for n in names if not n.startswith("rescam-")}
    assert tops == {"rescam"}, tops                       # no bare `models`, `inference`, ...
    for package in PACKAGE_DIR:
        assert package.replace(".", "/") + "/__init__.py" in names, package
    data = {pathlib.PurePosixPath(n).name for n in names if n.startswith("rescam/lexicon/data/")}
    shipped = {p.name for p in (ROOT / "lexicon" / "data").glob("*.toml")}
    assert shipped and data == shipped
