"""Ctrl-C and SIGTERM keep the work (hil.interrupts, hil.train.save): a
signal during a compile waits for the compile to end whole; one while a
training is written is said and the writing goes on, agent first; and Ctrl-C
in a training says at once what it saves. The `hil train` cases are real
processes sent real signals when their stderr says they reached the moment."""

import importlib.util
import os
import signal
import subprocess
import sys
import textwrap

import numba
import pytest
from numba.core import event

from hil import interrupts
from hil.cli import main
from hil.learning.agent_file import load_agent
from logs.reader import read_log

KERNEL = textwrap.dedent("""
    from numba import njit

    @njit(cache=True)
    def thrice(x):
        return 3 * x
""")


class SignalAtCompile(event.Listener):
    """Sends this process SIGTERM as a compile starts: the moment the
    issue's 'RuntimeError: no compiled object yet' came from."""

    def on_start(self, ev):
        os.kill(os.getpid(), signal.SIGTERM)

    def on_end(self, ev):
        pass


def test_a_signal_during_a_compile_is_raised_once_the_compile_is_whole(
    tmp_path, monkeypatch, capfd
):
    cache = tmp_path / "cache"
    cache.mkdir()
    monkeypatch.setattr(numba.config, "CACHE_DIR", str(cache))
    (tmp_path / "kernel_at_signal.py").write_text(KERNEL)
    spec = importlib.util.spec_from_file_location(
        "kernel_at_signal", tmp_path / "kernel_at_signal.py"
    )
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    with (
        interrupts.installed("hil test"),
        event.install_listener("numba:compile", SignalAtCompile()),
    ):
        with pytest.raises(KeyboardInterrupt):
            module.thrice(2)
    assert module.thrice.signatures  # compiled whole, despite the signal
    assert list(cache.rglob("*.nbi")) and list(cache.rglob("*.nbc"))  # and saved to the cache
    assert module.thrice(2) == 6
    err = capfd.readouterr().err
    assert "hil test: interrupted; stopping as soon as the compile in progress ends" in err


def test_a_signal_while_saving_is_said_and_does_not_stop_it(capfd):
    steps = ["the agent", "the curve", "the log (3 MB so far)"]

    def describe(now):
        return f"now {now}"

    with interrupts.installed("hil test"):
        with interrupts.saving(describe) as saving:
            saving.step(steps[1])
            os.kill(os.getpid(), signal.SIGINT)
            os.kill(os.getpid(), signal.SIGTERM)
            finished = True
        assert finished and saving.interrupted
        with pytest.raises(KeyboardInterrupt):  # outside it, a signal stops again
            os.kill(os.getpid(), signal.SIGTERM)
    err = capfd.readouterr().err
    assert err.count("hil test: interrupted; now the curve\n") == 2


def train_process(tmp_path, *argv):
    return subprocess.Popen(
        [
            sys.executable,
            "-m",
            "hil",
            "train",
            "--controller",
            "sa-mimo",
            "--out",
            str(tmp_path / "a.npz"),
            "--log",
            str(tmp_path / "a.mcap"),
            *argv,
        ],
        cwd=tmp_path,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


def signal_at(proc, marker: str, sig) -> list[str]:
    """Read stderr until a line holds `marker`, send `sig`, then read the rest."""
    lines = []
    for line in proc.stderr:
        lines.append(line)
        if marker in line:
            proc.send_signal(sig)
            break
    lines += proc.stderr.readlines()
    proc.wait(timeout=300)
    return lines


@pytest.fixture(scope="module")
def warm(tmp_path_factory):
    """The training's kernels compiled (and cached) before any process is timed by its lines."""
    folder = tmp_path_factory.mktemp("warm")
    assert (
        main(
            [
                "train",
                "--controller",
                "sa-mimo",
                "--episodes",
                "3",
                "--no-figure",
                "--out",
                str(folder / "w.npz"),
                "--log",
                str(folder / "w.mcap"),
            ]
        )
        == 0
    )


def test_sigterm_as_the_training_is_written_still_writes_the_agent_then_the_rest(tmp_path, warm):
    proc = train_process(tmp_path, "--episodes", "60")
    lines = signal_at(proc, "training done; saving the agent", signal.SIGTERM)
    assert proc.returncode == 130, "".join(lines)
    text = "".join(lines)
    assert "Traceback" not in text
    assert "hil train: interrupted; " in text and "stopping once they are written" in text
    agent = load_agent(tmp_path / "a.npz")
    assert agent.meta["episodes"] == 60 and not agent.meta["interrupted"]
    assert len((tmp_path / "a.csv").read_text().splitlines()) == 61
    assert (tmp_path / "a.png").exists() and (tmp_path / "a.svg").exists()
    log = read_log(tmp_path / "a.mcap")
    assert log.complete and "a.npz" in log.attachments
    best = [e for e in log.topic("/episode") if e["event"] == "start" and e["detail"] == "best"]
    assert len(best) <= 1  # logged unless it was a sample already


def test_ctrl_c_in_training_says_at_once_what_it_saves(tmp_path, warm):
    proc = train_process(tmp_path, "--episodes", "1000000", "--log-frames", "none", "--no-figure")
    lines = signal_at(proc, " episodes (", signal.SIGINT)  # the first progress line
    assert proc.returncode == 130, "".join(lines)
    said = [line for line in lines if line.startswith("hil train: interrupted; saving")]
    assert (
        said
        and said[0].startswith("hil train: interrupted; saving the agent, the curve and the log (")
        and said[0].endswith("so far)…\n")
    )
    agent = load_agent(tmp_path / "a.npz")
    assert 0 < agent.meta["episodes"] < 1_000_000 and agent.meta["interrupted"]
    assert read_log(tmp_path / "a.mcap").complete
