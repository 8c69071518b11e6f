"""Property-based tests of damaged logs (issue 28): a real log written by the
bench (once per session), cut and corrupted at random by Hypothesis, read
back. What each chunk held comes from the mcap library (tests/damaged_logs.py).

The properties:
- a load either succeeds or fails with the project's error in one line, and
  no other exception reaches the user;
- every intact episode of a damaged log is recovered (and matches its
  record), and each episode the damage touched is named, with the time span
  of the chunk that took it.
"""

import contextlib
import io
import tempfile
from pathlib import Path

import pytest
from damaged_logs import flip_in_chunk, session_p_log
from hypothesis import HealthCheck, given, settings, strategies as st

from hil.cli import main
from hil.offline.replay import EpisodeReader, check_episode
from logs.reader import LogError, LogStream, read_log

# modest: each example reads a 600 KB log (5-200 ms once compiled); the autouse fixture
# (a scratch folder, no user config) holds for every example alike
FAST = settings(
    max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)


@pytest.fixture(scope="session")
def p_facts(tmp_path_factory):
    return session_p_log(tmp_path_factory)


@contextlib.contextmanager
def damaged_copy(data: bytes):
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "damaged.mcap"
        path.write_bytes(data)
        yield path


def run(argv: list[str]) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(argv)
    return code, out.getvalue(), err.getvalue()


def damage(data: bytes, flips: list[tuple[float, int]], cut: float | None) -> bytes:
    out = bytearray(data)
    for at, mask in flips:
        out[min(int(at * len(out)), len(out) - 1)] ^= mask
    return bytes(out[: int(cut * len(out))] if cut is not None else out)


flips = st.lists(
    st.tuples(st.floats(0, 1, exclude_max=True), st.integers(1, 255)), min_size=0, max_size=4
)
cuts = st.none() | st.floats(0, 1)


@FAST
@given(flips=flips, cut=cuts)
def test_any_damage_loads_or_fails_in_one_line_never_otherwise(p_facts, flips, cut):
    with damaged_copy(damage(p_facts.path.read_bytes(), flips, cut)) as path:
        try:
            log = read_log(path)
        except LogError as exc:
            assert "\n" not in str(exc) and str(path) in str(exc)
        else:
            assert log.complete or log.problem  # a cut file says so
        code, out, err = run(["replay", str(path)])
        assert code in (0, 1, 2), (code, err)
        errors = [line for line in err.splitlines() if "error" in line]
        if code == 2:
            assert len(errors) == 1 and errors[0].startswith("hil replay: error: ")
        assert "Traceback" not in err


def recovered(path: Path):
    reader = EpisodeReader(LogStream(path))
    checks = {(c.run, c.episode): c for c in (check_episode(ep) for ep in reader)}
    return checks, {(e.run, e.episode): e for e in reader.lost}, reader


@FAST
@given(data=st.data())
def test_every_intact_episode_is_recovered_and_every_lost_one_named(p_facts, data):
    n = len(p_facts.chunks)
    chosen = sorted(
        data.draw(st.sets(st.integers(0, n - 1), min_size=1, max_size=n), label="damaged chunks")
    )
    at = data.draw(st.floats(0, 1, exclude_max=True), label="where in each chunk")
    mask = data.draw(st.integers(1, 255), label="bits flipped")
    with tempfile.TemporaryDirectory() as folder:
        path = flip_in_chunk(p_facts, chosen, Path(folder) / "d.mcap", at, mask)
        checks, lost, reader = recovered(path)
        touched = set().union(*(p_facts.chunks[i].episodes for i in chosen))
        for key in p_facts.episodes - touched:
            assert checks[key].matches and key not in lost, key
        spans = {(p_facts.chunks[i].start_ns, p_facts.chunks[i].end_ns): i for i in chosen}
        lines = reader.damage()
        for key in touched:
            assert key in lost, (key, lines)
            taken = [(c.start_ns, c.end_ns) for c in lost[key].chunks]
            assert taken and set(taken) <= set(spans), (key, taken)
            line = next(x for x in lines if x.startswith(f"episode {key[1]}: "))
            assert all(p_facts.span(spans[t]) in line for t in taken)
        # a damaged chunk that took no episode is still said
        unnamed = set(spans) - {(c.start_ns, c.end_ns) for e in lost.values() for c in e.chunks}
        assert unnamed == {(c.start_ns, c.end_ns) for c in reader.unexplained}


@FAST
@given(cut=st.integers(0, 1 << 30), damaged=st.booleans(), data=st.data())
def test_a_log_cut_anywhere_keeps_every_episode_before_the_cut(p_facts, cut, damaged, data):
    """Truncation at a random byte: every episode whose chunks all lie before
    the cut is recovered; with a damaged chunk too (no index to read then),
    the damage is said, and an episode it took between two that survive is
    named by the numbering."""
    whole = p_facts.path.read_bytes()
    cut %= len(whole) + 1
    n = len(p_facts.chunks)
    bad = data.draw(st.integers(0, n - 1), label="damaged chunk") if damaged else None
    source = p_facts.path
    with tempfile.TemporaryDirectory() as folder:
        if bad is not None:
            source = flip_in_chunk(p_facts, bad, Path(folder) / "flipped.mcap")
        path = Path(folder) / "cut.mcap"
        path.write_bytes(source.read_bytes()[:cut])
        try:
            checks, lost, reader = recovered(path)
        except LogError as exc:  # too little left to be a log of a run
            assert "\n" not in str(exc)
            assert cut <= p_facts.chunks[1].start_offset, (cut, exc)
            return
        before = [c for c in p_facts.chunks if c.start_offset + c.length <= cut]
        after = set().union(*(c.episodes for c in p_facts.chunks if c not in before))
        kept = set().union(*(c.episodes for c in before)) - after
        touched = p_facts.chunks[bad].episodes if bad is not None else set()
        if bad is not None and p_facts.chunks[bad] in before:
            assert reader.damage() and lost.keys() <= touched
            later = {k for k in kept if k[1] > max(e for _, e in touched)} if touched else set()
            if later:  # the numbering names what it took
                assert touched <= lost.keys()
        # without an index a damaged chunk is judged by its time span, so an
        # episode beside it (one whose /tf it held, say) may be set aside as
        # damaged too: never a false difference, and those further off match
        near = (
            set().union(
                *(p_facts.chunks[k].episodes for k in (bad - 1, bad, bad + 1) if 0 <= k < n)
            )
            if bad is not None
            else set()
        )
        for key in kept - touched:
            assert checks[key].matches is not False, key
            assert key in near or checks[key].matches, key
