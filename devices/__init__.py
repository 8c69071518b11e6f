"""The robot side of the link: physics, tracks, the IR array and the devices.

`devices` knows nothing of controllers, logs or the user interface.
"""

from devices.numba_cache import configure as _configure_numba_cache

# before any kernel is compiled or loaded (devices.numba_cache says why)
_configure_numba_cache()
