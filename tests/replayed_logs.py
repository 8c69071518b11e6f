"""A log's episodes replayed and checked all at once, in memory, for the tests
(the bench streams them: hil.offline.replay.EpisodeReader)."""

from hil.offline.replay import EpisodeCheck, EpisodeReader, ReplayedEpisode, check_episode
from logs.reader import LogContents, LogStream


def replay_episodes(log: LogStream | LogContents) -> list[ReplayedEpisode]:
    """Every episode of the log, re-run through the rules from its frames and
    commands alone (all in memory: EpisodeReader streams them)."""
    return list(EpisodeReader(log))


def check_episodes(log: LogStream | LogContents) -> list[EpisodeCheck]:
    """Every episode of the log replayed and held against its record."""
    return [check_episode(ep) for ep in EpisodeReader(log)]
