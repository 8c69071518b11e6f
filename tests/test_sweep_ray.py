"""hil sweep --engine ray: a small sweep on a local Ray of two CPUs gives the
local engine's table, byte for byte, started from a folder that holds another
`hil`, its workers running the driver's hil with the driver's numba cache; a
worker that runs another hil stops the sweep in one line; without Ray
installed, a clear message. One Ray for all (its start takes seconds)."""

from __future__ import annotations

import builtins
from pathlib import Path

import pytest
from test_sweep import TINY

import hil
from hil.errors import UsageError
from hil.sweep import ray_workers
from hil.sweep.engines import ray_session, run_sweep
from hil.sweep.spec import load_spec


def decoy_checkout(folder: Path) -> Path:
    """A folder holding packages named as ours that fail on import: where a
    process that imports from the working folder would get them."""
    for package in ("hil", "devices"):
        (folder / package).mkdir(parents=True)
        (folder / package / "__init__.py").write_text(
            f"raise ImportError('the decoy {package} in {folder} was imported')\n"
        )
    return folder


def test_ray_from_another_checkout_runs_the_drivers_hil_and_gives_the_local_table(
    write, tmp_path, monkeypatch
):
    import numba
    import ray

    assert not ray.is_initialized()
    spec = load_spec(write("tiny.toml", TINY))
    local = run_sweep(spec, tmp_path / "local", workers=1)
    monkeypatch.chdir(decoy_checkout(tmp_path / "checkout"))
    with ray_session(2, None) as cpus:
        assert cpus == 2
        on_ray = run_sweep(spec, tmp_path / "ray", engine="ray", workers=2, batch_size=3)
        assert ray.is_initialized()  # a Ray the sweep did not start, it leaves
        workers = ray.get([ray.remote(ray_workers.here).remote() for _ in range(4)])

        # a worker that runs another hil than the driver refuses the sweep
        driver = ray_workers.here()
        elsewhere = ray_workers.Origin(driver.host, "/elsewhere/hil", driver.code, driver.cache)
        monkeypatch.setattr(ray_workers, "here", lambda: elsewhere)  # the driver's only
        with pytest.raises(UsageError) as refused:
            run_sweep(spec, tmp_path / "refused", engine="ray", workers=2)
    assert not ray.is_initialized()  # the session stops the Ray it started
    assert Path.cwd() == tmp_path / "checkout"  # the working folder, as it was

    for name in ("table.csv", "table.json"):
        assert (tmp_path / "ray" / name).read_bytes() == (tmp_path / "local" / name).read_bytes()
    assert local.rows == on_ray.rows and on_ray.batches == 3 and on_ray.computed == 8
    # the workers imported the driver's files and cache their kernels in the driver's folder
    assert set(workers) == {driver}
    assert driver.package == str(Path(hil.__file__).resolve().parent)
    assert driver.cache == numba.config.CACHE_DIR and Path(driver.cache).is_dir()
    assert str(refused.value) == (
        f"the Ray workers import hil from {driver.package}, the driver"
        f" from /elsewhere/hil: start Ray (ray start) from the driver's"
        f" environment"
    )


def test_without_ray_the_engine_says_how_to_install_it(write, tmp_path, monkeypatch):
    real = builtins.__import__

    def no_ray(name, *args, **kwargs):
        if name == "ray" or name.startswith("ray."):
            raise ImportError("No module named 'ray'")
        return real(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", no_ray)
    spec = load_spec(write("tiny.toml", TINY))
    with pytest.raises(
        UsageError,
        match=r"--engine ray needs Ray, which is not installed: pip"
        r" install 'hil\[ray\]'",
    ):
        run_sweep(spec, tmp_path / "x", engine="ray", workers=2)
