"""The robot side of the link: physics, tracks, the IR array and the devices.

`devices` knows nothing of controllers, logs or the user interface.
"""
