"""What the user installs is what is tested (issue 27): the wheel holds every
file of the packages, and the suite imports the installed packages, not the
checkout's folders (docs/architecture.md, "What CI tests: the installed wheel").

The files the wheel must hold are found by walking the package folders, not
listed by hand: every file there is either Python or data the code reads at
run time (the TUI's stylesheet, the built-in tracks and profiles, the DBC
file, the firmware's sources and Makefile), so a file added later is checked
without anyone remembering to list it. Only what a build or a run leaves
beside the sources (caches, build folders, hidden files) is left out.
"""

from __future__ import annotations

import importlib
import json
import os
import shutil
import subprocess
import sys
import tomllib
import zipfile
from collections.abc import Iterator
from importlib.metadata import PackageNotFoundError, distribution
from pathlib import Path
from urllib.parse import unquote, urlparse

import pytest

ROOT = Path(__file__).resolve().parents[1]
PYPROJECT = tomllib.loads((ROOT / "pyproject.toml").read_text())
# the top-level packages, from setuptools' own include patterns ("hil*" -> hil)
PACKAGES = [p.rstrip("*") for p in PYPROJECT["tool"]["setuptools"]["packages"]["find"]["include"]]
# left beside the sources by Python, numba, setuptools or an in-tree `make`: never shipped
ARTEFACT_FOLDERS = ("__pycache__", "build")
# .ci/run sets it: an editable install (the checkout itself) is then a failure
REQUIRE_WHEEL = "HIL_REQUIRE_WHEEL"


def is_artefact(name: str) -> bool:
    return name in ARTEFACT_FOLDERS or name.startswith(".") or name.endswith((".pyc", "~"))


def package_files() -> list[str]:
    """Every file of the packages in this checkout, as the wheel names it (tui/bench.tcss)."""
    found = []
    for package in PACKAGES:
        for folder, subfolders, files in os.walk(ROOT / package):
            subfolders[:] = [d for d in subfolders if not is_artefact(d)]
            found += [
                (Path(folder) / f).relative_to(ROOT).as_posix() for f in files if not is_artefact(f)
            ]
    return sorted(found)


@pytest.fixture(scope="session")
def wheel(tmp_path_factory) -> Iterator[zipfile.ZipFile]:
    """The wheel `pip install .` would install, built once, offline, from a
    copy of the sources (setuptools reuses a build/ folder, whose stale files
    would end up in the wheel)."""
    top = tmp_path_factory.mktemp("wheel")
    source = top / "source"
    source.mkdir()
    for name in ("pyproject.toml", PYPROJECT["project"]["readme"]):
        shutil.copy2(ROOT / name, source / name)
    for package in PACKAGES:
        shutil.copytree(
            ROOT / package,
            source / package,
            ignore=lambda _, names: [n for n in names if is_artefact(n)],
        )
    done = subprocess.run(
        [
            sys.executable,
            "-m",
            "pip",
            "wheel",
            "--no-deps",
            "--no-build-isolation",
            "--no-index",
            "-q",
            "-w",
            str(top / "dist"),
            str(source),
        ],
        capture_output=True,
        text=True,
        timeout=600,
        check=False,
    )
    assert done.returncode == 0, f"pip wheel failed:\n{done.stdout}{done.stderr}"
    (built,) = (top / "dist").glob("hil-*.whl")
    with zipfile.ZipFile(built) as archive:
        yield archive


def test_the_walk_finds_the_data_files_the_code_reads():
    # the two kinds the walk must not lose: the TUI's stylesheet (the file
    # issue 27 found missing) as the app names it, and the firmware's sources
    from tui.app import ViewsApp

    files = package_files()
    assert f"tui/{ViewsApp.CSS_PATH}" in files
    assert "devices/firmware/Makefile" in files and "devices/firmware/src/main.c" in files
    assert not [f for f in files if "__pycache__" in f or f.endswith(".pyc")]


def test_the_wheel_holds_every_file_of_the_packages(wheel):
    shipped = set(wheel.namelist())
    missing = [f for f in package_files() if f not in shipped]
    data = [f for f in missing if not f.endswith(".py")]
    assert not data, (
        f"the wheel lacks {', '.join(data)}: list them in pyproject.toml's"
        " [tool.setuptools.package-data]"
    )
    assert not missing, (
        f"the wheel lacks {', '.join(missing)}: is their folder a package (an __init__.py)?"
    )


def installed_from() -> tuple[bool, Path | None]:
    """(editable, the folder an editable install points at) for the `hil` distribution."""
    try:
        dist = distribution("hil")
    except PackageNotFoundError:
        pytest.fail(
            "hil is not installed: the README's test command installs it"
            " (pip install '.[test]') and tests that install",
            pytrace=False,
        )
    direct = json.loads(dist.read_text("direct_url.json") or "{}")
    if not direct.get("dir_info", {}).get("editable", False):
        return False, None
    return True, Path(unquote(urlparse(direct["url"]).path)).resolve()


def imported_from(package: str) -> Path:
    """The folder `package` was imported from; a namespace package (no
    __init__.py: a folder of that name earlier on sys.path, such as one in
    tests/, which pytest puts there) is a failure of its own."""
    module = importlib.import_module(package)
    assert module.__file__ is not None, (
        f"{package} is a namespace package from {list(module.__path__)}: a folder named"
        f" {package} shadows the installed package; rename it"
    )
    return Path(module.__file__).resolve().parent


def test_the_packages_under_test_are_the_installed_ones():
    editable, source = installed_from()
    if editable:
        assert os.environ.get(REQUIRE_WHEEL) != "1", (
            f"{REQUIRE_WHEEL}=1 and hil is an editable install of {source}: CI tests the wheel,"
            " installed with pip install '.[test]' (not -e)"
        )
        for package in PACKAGES:
            where = imported_from(package)
            assert where == ROOT / package, (
                f"{package} imported from {where}, not this checkout's {ROOT / package}"
                f" (hil is an editable install of {source})"
            )
        return
    site = Path(distribution("hil").locate_file("")).resolve()
    # pip's build leaves hil.egg-info in the checkout: with the checkout on
    # sys.path, that is the distribution found, and the checkout its folder
    assert site != ROOT, (
        "hil's metadata was found in the checkout itself (hil.egg-info), so the checkout is on"
        " sys.path: run the tests as the README does, `python -P -m pytest`"
    )
    for package in PACKAGES:
        where = imported_from(package)
        assert where == site / package, (
            f"{package} imported from {where}, not from the installed {site / package}: run"
            " the tests as the README does, `python -P -m pytest` (-P keeps the checkout off"
            " sys.path)"
        )
    # and the install is this checkout's, not an older one: else the suite
    # would test code that is not the code beside it
    differ = [
        f
        for f in package_files()
        if not (site / f).is_file() or (site / f).read_bytes() != (ROOT / f).read_bytes()
    ]
    assert not differ, (
        f"the installed hil ({site}) differs from this checkout in"
        f" {', '.join(differ[:5])}{' ...' if len(differ) > 5 else ''}:"
        " reinstall it, pip install '.[test]'"
    )


def test_ci_requires_the_wheel_for_the_readmes_test_command():
    # tests/test_firmware_skip.py checks that .ci/run runs the README's line verbatim
    ci = (ROOT / ".ci" / "run").read_text().splitlines()
    (runs,) = [i for i, line in enumerate(ci) if "-m pytest" in line and not line.startswith("#")]
    assert ci.index(f"export {REQUIRE_WHEEL}=1") < runs
    assert ci.index("python3 -m venv --clear .venv") < runs  # a fresh venv
