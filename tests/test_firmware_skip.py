"""Without the AVR toolchain the firmware tests are skipped with a line that
says what to install, and HIL_REQUIRE_FIRMWARE=1 (.ci/run) makes that a
failure (tests/conftest.py). Checked by running pytest on one firmware test
with the toolchain hidden from PATH: a folder of links to every program of
/usr/bin but avr-*, simavr* and socat."""

import os
import subprocess
import sys
from pathlib import Path

import pytest
from conftest import FIRMWARE_PACKAGES  # tests/ is on sys.path under pytest

REPO = Path(__file__).resolve().parents[1]
ONE_FIRMWARE_TEST = "tests/test_firmware.py::test_hello_answers_info_and_a_wrong_version_an_error"
HIDDEN = ("avr-", "simavr")


@pytest.fixture(scope="module")
def path_without_the_toolchain(tmp_path_factory) -> str:
    folder = tmp_path_factory.mktemp("nobin")
    for name in os.listdir("/usr/bin"):  # /bin is /usr/bin on Debian and Ubuntu
        if not name.startswith(HIDDEN) and name != "socat":
            (folder / name).symlink_to(os.path.join("/usr/bin", name))
    return f"/usr/local/bin:{folder}"


def run_pytest(path: str, require: bool) -> subprocess.CompletedProcess:
    # .ci/run sets HIL_REQUIRE_FIRMWARE=1 for the whole suite: each run here says its own
    environment = {k: v for k, v in os.environ.items() if k != "HIL_REQUIRE_FIRMWARE"}
    environment["PATH"] = path
    if require:
        environment["HIL_REQUIRE_FIRMWARE"] = "1"
    # -P as in the README's test command: the installed packages, not the checkout's
    return subprocess.run(
        [sys.executable, "-P", "-m", "pytest", "-p", "no:cacheprovider", "-rs", ONE_FIRMWARE_TEST],
        cwd=REPO,
        env=environment,
        capture_output=True,
        text=True,
        timeout=600,
        check=False,
    )


def test_without_the_toolchain_the_firmware_tests_skip_saying_what_to_install(
    path_without_the_toolchain,
):
    done = run_pytest(path_without_the_toolchain, require=False)
    assert done.returncode == 0, done.stdout + done.stderr
    assert "1 skipped" in done.stdout
    assert (
        "missing avr-gcc (gcc-avr), avr-size (binutils-avr), avr-nm (binutils-avr)" in done.stdout
    )
    assert f"sudo apt-get install {FIRMWARE_PACKAGES}" in done.stdout
    assert FIRMWARE_PACKAGES == (
        "make gcc gcc-avr avr-libc binutils-avr simavr libsimavr-dev libelf-dev"
    )


def test_hil_require_firmware_turns_the_skip_into_a_failure(path_without_the_toolchain):
    done = run_pytest(path_without_the_toolchain, require=True)
    assert done.returncode == 1, done.stdout + done.stderr
    assert "skipped" not in done.stdout
    assert (
        "HIL_REQUIRE_FIRMWARE=1 and the firmware-in-the-loop test: needs the AVR toolchain"
        in done.stdout
    )


def test_ci_runs_the_readmes_test_command_verbatim_requiring_the_firmware_tests():
    readme = (REPO / "README.md").read_text()
    command = (
        "python3 -m venv .venv && .venv/bin/pip install -q '.[test]' &&"
        " .venv/bin/python -P -m pytest"
    )
    assert f"```sh\n{command}\n```" in readme
    ci = (REPO / ".ci" / "run").read_text().splitlines()
    assert ci.index(command) > ci.index("export HIL_REQUIRE_FIRMWARE=1")
