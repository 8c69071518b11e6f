"""Which episodes a damaged log lost, named from what survived of it.

A damaged chunk (logs.reader skips it) can take a whole episode with it: its
start event, its frames and its end event. Nothing of it is then read, so it
cannot be listed by what was read; it is found by what was read around it:

- episodes are numbered one after the other within a run, from 1 (but in a
  batch training's log), so a number missing between two episodes that were
  read, or before the first one read, where a damaged chunk lies in between,
  is an episode that chunk took;
- the file's message index (outside the chunks' compressed data) gives the
  log time of every /episode message a damaged chunk held: events after the
  last episode read (or before the first) are episodes lost at the end (or
  the start) of a run, one per event pair (per end event where the run logs
  no start events: training without frames);
- an episode whose start event was read but none of its frames, where a
  damaged chunk overlaps, lost its frames;
- an episode of which some frames were read and a damaged chunk overlaps its
  span lost some of its frames (hil.offline.replay marks it `damaged`).

A damaged chunk that took none of these is said on its own ("held no
episode's events" or, in a file without an index, "what it held is not
known").
"""

from __future__ import annotations

from dataclasses import dataclass, field

from logs.reader import LostChunk

END_OF_TIME = 1 << 63


@dataclass
class EpisodeRange:
    """Consecutive episode numbers of one run that were read, and the log
    times of their first and last message read."""

    first: int
    last: int
    first_ns: int
    last_ns: int


@dataclass
class SeenEpisodes:
    """The episode numbers read in each run, as ranges (a training log holds
    hundreds of thousands of episodes: one range, not one entry each)."""

    ranges: dict[int, list[EpisodeRange]] = field(default_factory=dict)
    starts: set[int] = field(default_factory=set)  # runs that log start events

    def saw(self, run: int, episode: int, first_ns: int, last_ns: int) -> None:
        ranges = self.ranges.setdefault(run, [])
        if ranges:
            r = ranges[-1]
            if r.first <= episode <= r.last + 1:
                r.last = max(r.last, episode)
                r.first_ns, r.last_ns = min(r.first_ns, first_ns), max(r.last_ns, last_ns)
                return
            if any(x.first <= episode <= x.last for x in ranges):
                return  # read again (a training log's best episode's frames)
        ranges.append(EpisodeRange(episode, episode, first_ns, last_ns))

    def merged(self, run: int) -> list[EpisodeRange]:
        """The run's ranges in episode order, touching ones joined."""
        out: list[EpisodeRange] = []
        for r in sorted(self.ranges.get(run, []), key=lambda x: x.first):
            if out and r.first <= out[-1].last + 1:
                o = out[-1]
                o.last = max(o.last, r.last)
                o.first_ns, o.last_ns = min(o.first_ns, r.first_ns), max(o.last_ns, r.last_ns)
            else:
                out.append(EpisodeRange(r.first, r.last, r.first_ns, r.last_ns))
        return out


@dataclass
class LostEpisode:
    run: int
    episode: int
    what: str  # "lost", "its frames lost", "some of its frames lost"
    chunks: list[LostChunk]


def overlapping(chunks: list[LostChunk], first_ns: int, last_ns: int) -> list[LostChunk]:
    return [
        c
        for c in chunks
        if c.start_ns <= last_ns and c.end_ns >= first_ns and (c.start_ns, c.end_ns) != (0, 0)
    ]


def lost_episodes(
    seen: SeenEpisodes,
    chunks: list[LostChunk],
    partly: list[tuple[tuple[int, int], str, int, int]],
    starts_logged: bool = True,
) -> tuple[list[LostEpisode], list[LostChunk]]:
    """The episodes the damaged `chunks` took, in (run, episode) order, and
    the chunks that took none. `partly`: episodes read in part, as (key,
    what, first_ns, last_ns). `starts_logged`: whether the log's episodes
    have start events (all but a batch training's), for a log of which no
    episode was read at all: its episodes are then counted from run 1's
    episode 1, as the bench numbers them."""
    if not chunks:
        return [], []
    found: dict[tuple[int, int], LostEpisode] = {}
    used: set[int] = set()

    def lose(key: tuple[int, int], what: str, taken: list[LostChunk]) -> None:
        if key not in found:
            found[key] = LostEpisode(key[0], key[1], what, [])
        chunks = found[key].chunks
        chunks += [c for c in taken if all(c is not x for x in chunks)]
        chunks.sort(key=lambda c: c.start_ns)
        used.update(id(c) for c in taken)

    for key, what, first_ns, last_ns in partly:
        taken = overlapping(chunks, first_ns, last_ns)
        if taken:  # an episode with no end read: the first chunk after its start
            lose(key, what, taken if last_ns < END_OF_TIME else taken[:1])
    explained: list[tuple[int, int]] = []  # log-time windows accounted for
    for run in sorted(seen.ranges):
        ranges = seen.merged(run)
        for r in ranges:
            explained.append((r.first_ns, r.last_ns))
        for before, after in zip(ranges, ranges[1:]):
            taken = overlapping(chunks, before.last_ns, after.first_ns)
            if taken:
                explained.append((before.last_ns, after.first_ns))
                for episode in range(before.last + 1, after.first):
                    lose((run, episode), "lost", taken)
    if starts_logged:  # the bench numbers a run's episodes from 1 (hil.run_log)
        for run in sorted(seen.ranges):
            first = seen.merged(run)[0]
            if first.first == 1:
                continue
            since = max(
                [
                    r.last_ns
                    for other, rs in seen.ranges.items()
                    if other != run
                    for r in rs
                    if r.last_ns <= first.first_ns
                ],
                default=0,
            )
            taken = [
                c
                for c in chunks
                if since <= c.start_ns
                and c.end_ns <= first.first_ns
                and (c.start_ns, c.end_ns) != (0, 0)
            ]
            if taken:
                explained.append((taken[0].start_ns, first.first_ns))
                for episode in range(1, first.first):
                    lose((run, episode), "lost", taken)
    events = [
        (t, chunk)
        for chunk in chunks
        if chunk.held is not None
        for t in chunk.held.get("/episode", ())
        if not any(a <= t <= b for a, b in explained)
    ]
    if events and not seen.ranges:  # nothing read: count from before run 1's first
        seen = SeenEpisodes({1: [EpisodeRange(0, 0, 0, 0)]}, {1} if starts_logged else set())
    for run, episode, taken in _at_the_edges(seen, events):
        lose((run, episode), "lost", taken)
    lost = sorted(found.values(), key=lambda e: (e.run, e.episode))
    return lost, [c for c in chunks if id(c) not in used]


def _at_the_edges(seen: SeenEpisodes, events: list[tuple[int, LostChunk]]):
    """Episode events lost after the last episode read of a run (or before its
    first), as the episodes they were: each event goes to the run read last
    before it (or first after it); counted outwards from the episodes read,
    each pair of events (each end event, where the run logs no start events)
    is the next episode number out. Yields (run, episode, its chunks)."""
    edges = {run: (rs[0], rs[-1]) for run in seen.ranges if (rs := seen.merged(run))}
    if not events or not edges:
        return
    after: dict[int, list[tuple[int, LostChunk]]] = {}
    before: dict[int, list[tuple[int, LostChunk]]] = {}
    for t, chunk in events:
        earlier = [run for run, (_, last) in edges.items() if last.last_ns <= t]
        if earlier:
            after.setdefault(max(earlier, key=lambda r: edges[r][1].last_ns), []).append((t, chunk))
        else:
            before.setdefault(min(edges, key=lambda r: edges[r][0].first_ns), []).append((t, chunk))
    for run, (first, last) in edges.items():
        per_episode = 2 if run in seen.starts else 1
        outward = [
            (sorted(after.get(run, []), key=lambda e: e[0]), last.last, 1),
            (sorted(before.get(run, []), key=lambda e: -e[0]), first.first, -1),
        ]
        for lost_events, edge, step in outward:
            for k in range(0, len(lost_events), per_episode):
                episode = edge + step * (k // per_episode + 1)
                if episode < 1:
                    break
                taken = []
                for _, chunk in lost_events[k : k + per_episode]:
                    if all(chunk is not c for c in taken):
                        taken.append(chunk)
                yield run, episode, taken


def describe(lost: LostEpisode, span, several_runs: bool) -> str:
    """ "episode 2: lost (chunk at 5.48-10.46 s damaged)"; `span(a, b)` says a
    log-time span."""
    name = f"run {lost.run} episode {lost.episode}" if several_runs else f"episode {lost.episode}"
    return f"{name}: {lost.what} ({chunks_text(lost.chunks, span)} damaged)"


def chunks_text(chunks: list[LostChunk], span) -> str:
    spans = [span(c.start_ns, c.end_ns) for c in chunks]
    return f"chunk{'s' if len(spans) > 1 else ''} at {', '.join(spans)}"


def unexplained_text(chunk: LostChunk, span) -> str:
    """What is said of a damaged chunk that took no episode."""
    if chunk.held is None:
        return (
            f"{chunks_text([chunk], span)} damaged: what it held is not known (the file"
            f" has no index to say)"
        )
    topics = ", ".join(f"{topic} {len(times)}" for topic, times in sorted(chunk.held.items()))
    return (
        f"{chunks_text([chunk], span)} damaged: no episode was lost with it (it held"
        f" {topics or 'no messages'})"
    )
