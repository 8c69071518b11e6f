"""Tracks: the TOML format, the geometry, and the raster the IR array reads."""

from devices.world.tracks.geometry import Centreline, Markers, Pose, Segment, Track
from devices.world.tracks.loader import builtin_names, load_track, resolve_track

__all__ = [
    "Centreline",
    "Markers",
    "Pose",
    "Segment",
    "Track",
    "builtin_names",
    "load_track",
    "resolve_track",
]
