"""The bench: controllers, the episode loop, the five-try protocol, the CLI."""

import devices as _devices  # noqa: F401  (first: it points numba's cache, devices.numba_cache)

__version__ = "0.1.0"
