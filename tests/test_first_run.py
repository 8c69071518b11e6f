"""The first run's compile is said before it starts, and only then
(hil.first_run): a kernel whose cache folder is empty is announced, one whose
cache is warm is not; `hil eval` says it on stderr, its stdout stays JSON."""

import importlib.util
import json
import os
import subprocess
import sys
import textwrap

import numba
import pytest

from hil import first_run
from hil.cli import main

KERNEL = textwrap.dedent("""
    from numba import njit

    @njit(cache=True)
    def twice(x):
        return 2 * x
""")


def fresh_module(path, name):
    """The module at `path`, imported anew: a new dispatcher, which has compiled nothing."""
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture
def probe(tmp_path, monkeypatch):
    """A one-kernel package `probe` and an empty cache folder of its own."""
    source = tmp_path / "src" / "probe"
    source.mkdir(parents=True)
    (source / "kernel.py").write_text(KERNEL)
    cache = tmp_path / "cache"
    cache.mkdir()
    monkeypatch.setattr(numba.config, "CACHE_DIR", str(cache))
    return source / "kernel.py", cache


def test_an_empty_cache_is_announced_once_and_a_warm_one_not_at_all(probe):
    path, cache = probe
    stage = first_run.Stage("the probe", 3)
    said = []
    with first_run.announcing(stage, said.append, packages=("probe",)):
        kernel = fresh_module(path, "probe.kernel")
        assert kernel.twice(21) == 42
        assert kernel.twice(2.5) == 5.0  # a second compile in the same scope: no second line
    assert said == ["compiling the probe (first run, about 3 s; cached after)"]
    assert any(cache.rglob("*.nbi"))  # numba's index for the kernel, written
    with first_run.announcing(stage, said.append, packages=("probe",)):
        assert fresh_module(path, "probe.kernel").twice(21) == 42  # loaded from the cache
    assert len(said) == 1


def test_a_compile_of_anothers_kernel_is_not_announced(probe):
    path, _ = probe
    said = []
    with first_run.announcing(first_run.Stage("ours", 1), said.append, packages=("hil",)):
        assert fresh_module(path, "probe.kernel").twice(1) == 2
    assert said == []


def test_an_inner_scope_announces_its_own_stage(probe):
    path, _ = probe
    said = []
    with first_run.announcing(first_run.Stage("the outer", 1), said.append, packages=("probe",)):
        with first_run.announcing(
            first_run.Stage("the inner", 2), said.append, packages=("probe",)
        ):
            fresh_module(path, "probe.kernel").twice(1)
    assert said == ["compiling the inner (first run, about 2 s; cached after)"]


def test_each_command_says_what_it_compiles():
    from hil.cli import build_parser

    parser = build_parser()
    stage = lambda *argv: first_run.stage_of(parser.parse_args(list(argv)))  # noqa: E731
    assert stage("train", "--controller", "sa-mimo") is first_run.TRAINER
    assert stage("train", "--controller", "sa-mimo", "--device", "emulator") is first_run.SIMULATOR
    assert stage("eval") is first_run.SIMULATOR
    assert stage("tune") is first_run.BATCH
    assert stage("tui") is None  # it owns the terminal: it says its own


def hil(*argv, env=None):
    return subprocess.Popen(
        [sys.executable, "-m", "hil", *argv],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
    )


def test_hil_eval_says_its_first_compile_on_stderr_before_anything_else(tmp_path):
    env = {**os.environ, "XDG_CACHE_HOME": str(tmp_path / "empty-cache")}
    env.pop("NUMBA_CACHE_DIR", None)
    proc = hil("eval", "--tries", "1", "--json", "--no-log", env=env)
    try:
        first = proc.stderr.readline()  # the compile takes seconds: stopped once said
    finally:
        proc.kill()
        out, _ = proc.communicate()
    assert first == (
        "hil eval: compiling the simulator and the controllers (first run, about"
        " 10 s; cached after)\n"
    )
    assert out == ""


def test_hil_eval_on_a_warm_cache_says_nothing_and_prints_pure_json(capsys):
    assert main(["eval", "--tries", "1", "--no-log"]) == 0  # warms this source's cache
    capsys.readouterr()
    proc = hil("eval", "--tries", "1", "--json", "--no-log")
    out, err = proc.communicate(timeout=300)
    assert proc.returncode == 0, err
    assert "compiling" not in err
    assert json.loads(out)["best_score"] > 0
