"""pyproject.toml lists every Python package by hand (its data folders are mapped packages, which
setuptools' discovery cannot mix with): a new package folder must be added there, or the wheel
would lack it. The data patterns must match every source file of fmus/."""

import tomllib

from project import ROOT

import cosim
from cosim import resources


def _pyproject() -> dict:
    return tomllib.loads((ROOT / "pyproject.toml").read_text())


def test_every_python_package_is_listed():
    listed = set(_pyproject()["tool"]["setuptools"]["packages"])
    found = {".".join(p.parent.relative_to(ROOT).parts) for top in ("cosim", "controllers")
             for p in (ROOT / top).rglob("__init__.py") if "__pycache__" not in p.parts}
    data = {name for name in listed if name.startswith("cosim._data")}
    assert listed - data == found
    assert data == {"cosim._data", "cosim._data.fmus", "cosim._data.scenarios", "cosim._data.modelica"}


def test_the_package_data_patterns_cover_every_source_file():
    config = _pyproject()["tool"]["setuptools"]
    patterns = config["package-data"]
    for package, folder in config["package-dir"].items():
        root = ROOT / folder
        if package == "cosim._data":
            files = [root / "LICENSE"]
        else:
            files = [p for p in root.rglob("*") if p.is_file() and p.relative_to(root).parts[0] not in ("build", "prebuilt")
                     and "__pycache__" not in p.parts]
        assert files, package
        shipped = {f for pattern in patterns[package] for f in root.glob(pattern) if f.is_file()}  # as setuptools globs
        missing = [f.relative_to(ROOT).as_posix() for f in files if f not in shipped]
        assert missing == [], f"not shipped by {patterns[package]}: {missing}"


def test_the_version_and_the_distribution_name():
    assert _pyproject()["project"]["name"] == resources.DISTRIBUTION == "cosim-fmu"
    assert _pyproject()["project"]["dynamic"] == ["version"] and cosim.__version__ == "0.2.0"
    assert f"## {cosim.__version__} " in (ROOT / "CHANGELOG.md").read_text()
    assert "BSD 2-Clause" in (ROOT / "LICENSE").read_text()
    assert not resources.installed() and resources.data_dir("fmus") == ROOT / "fmus"
