"""A Ray worker may run a sweep's tasks only with the driver's hil
(hil.sweep.ray_workers): the same code anywhere, the same files on the driver's
machine. (Ray itself: tests/test_sweep_ray.py.)"""

from __future__ import annotations

import os
from pathlib import Path

import pytest

import hil
from hil.sweep import ray_workers
from hil.sweep.ray_workers import Origin, WrongWorker, code_digest, mismatch, run_checked

DRIVER = Origin("bench", "/venv/site-packages/hil", "c0de", "/cache/abc-123")


def test_the_same_hil_may_run_and_the_cache_folder_is_not_asked():
    assert mismatch(DRIVER, DRIVER) is None
    assert mismatch(DRIVER, Origin("bench", DRIVER.package, "c0de", "/other/cache")) is None
    # another machine: installed anywhere, the same code
    assert mismatch(DRIVER, Origin("node2", "/opt/env/hil", "c0de", "/x")) is None


def test_other_files_on_this_machine_or_other_code_anywhere_are_refused():
    assert mismatch(DRIVER, Origin("bench", "/work/checkout/hil", "c0de", "")) == (
        "the Ray workers import hil from /work/checkout/hil, the driver from"
        " /venv/site-packages/hil: start Ray (ray start) from the driver's environment"
    )
    assert mismatch(DRIVER, Origin("node2", "/opt/env/hil", "beef", "")) == (
        "the Ray worker on node2 runs other code than the driver: hil from /opt/env/hil, the"
        " driver's from /venv/site-packages/hil on bench; install the same hil on every node"
    )


def test_a_task_runs_only_on_a_worker_that_matches():
    me = ray_workers.here()
    assert run_checked(me, lambda a, b: a + b, 2, 3) == 5
    with pytest.raises(WrongWorker, match="the driver from /venv/site-packages/hil"):
        run_checked(Origin(me.host, DRIVER.package, me.code, me.cache), lambda: 1)


def test_this_process_knows_its_hil_and_its_code(tmp_path):
    me = ray_workers.here()
    assert me.package == str(Path(hil.__file__).resolve().parent)
    assert me.code == code_digest(Path(hil.__file__).resolve().parents[1])
    # the digest is the files' content, wherever they are and whatever their times
    for name in ("a", "b"):
        (tmp_path / name / "hil").mkdir(parents=True)
        (tmp_path / name / "hil" / "x.py").write_text("x = 1\n")
    os.utime(tmp_path / "b" / "hil" / "x.py", (1, 1))
    assert code_digest(tmp_path / "a") == code_digest(tmp_path / "b")
    (tmp_path / "b" / "hil" / "x.py").write_text("x = 2\n")
    assert code_digest(tmp_path / "a") != code_digest(tmp_path / "b")


def test_ray_is_started_from_the_folder_of_the_drivers_hil(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    with ray_workers.from_drivers_hil():
        assert Path.cwd() == Path(hil.__file__).resolve().parents[1]
    assert Path.cwd() == tmp_path


def test_a_worker_that_cannot_run_the_drivers_hil_is_said_in_one_line():
    from ray.exceptions import RaySystemError, RayTaskError

    def failed(cause: Exception) -> RayTaskError:
        return RayTaskError("run_checked", "Traceback ...", cause)

    assert ray_workers.refusal(failed(WrongWorker("the Ray workers import hil from /a"))) == (
        "the Ray workers import hil from /a"
    )
    # as Ray reports a worker whose hil failed to import (tests/test_sweep_ray.py before the fix)
    decoy = RaySystemError("the decoy hil in /w was imported\ntraceback: Traceback ...")
    assert ray_workers.refusal(failed(decoy)) == (
        "a Ray worker could not load the sweep's task: System error: the decoy hil in /w was"
        " imported (do the workers import the driver's hil? docs/sweep.md, Engines)"
    )
    # any other failure is the task's own: not ours to rename
    assert ray_workers.refusal(failed(ValueError("bad"))) is None
    assert ray_workers.refusal(ValueError("bad")) is None


def test_an_empty_cache_is_one_without_any_kernel(tmp_path, monkeypatch):
    import numba

    monkeypatch.setattr(numba.config, "CACHE_DIR", str(tmp_path))
    (tmp_path / "hil_0123").mkdir()  # numba makes the folders first
    assert ray_workers.cache_is_empty()
    (tmp_path / "hil_0123" / "trainer._train_agent-371.py311.nbi").write_bytes(b"")
    assert not ray_workers.cache_is_empty()
    monkeypatch.setattr(numba.config, "CACHE_DIR", "")  # numba's default, beside the source:
    assert not ray_workers.cache_is_empty()  # not ours to judge


def test_the_warm_up_takes_the_first_point_of_each_kind(write):
    from test_sweep import TINY

    from hil.sweep.spec import load_spec, points

    spec = load_spec(write("kinds.toml", TINY + '[[learner]]\nname = "p"\nkp = [2.0, 4.0]\n'))
    todo = points(spec)
    firsts = [next(p for p in todo if p.learner == name) for name in ("eps-miso", "sa-mimo", "p")]
    assert ray_workers.warm_up_points(todo) == firsts
    assert ray_workers.warm_up_points(todo[::-1]) == [
        next(p for p in todo[::-1] if p.learner == name) for name in ("p", "sa-mimo", "eps-miso")
    ]
