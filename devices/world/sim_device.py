"""The in-process simulator as a device: a BatchSim of one robot."""

from __future__ import annotations

import numpy as np

from devices.device import Device, DeviceInfo, GroundTruth, MotorCommand, SensorFrame
from devices.world.profiles import RobotProfile
from devices.world.sim import physics
from devices.world.sim.batch import BatchSim
from devices.world.tracks import Track


class SimDevice(Device):
    def __init__(self, profile: RobotProfile, track: Track, model: str | None = None) -> None:
        self.profile, self.track, self.model = profile, track, model
        # what moves the robot as the headers say it (dynamics on paper-real), and
        # the names as a robot's hello gives them (devices/transports/identity.py)
        motion = (
            f"{model} kinematics"
            if model
            else (profile.motion if profile.dynamic else f"{profile.kinematics} kinematics")
        )
        self.info = DeviceInfo(
            "sim",
            f"simulator: robot {profile.name}, track {track.name}, {motion}",
            profile.sensor_count,
            profile.ts_s,
            ground_truth=True,
        )
        self.sim: BatchSim | None = None
        self.seq = 0
        # One robot, stepped once per frame (1000 times a second at Ts = 1 ms):
        # the kernel writes into these buffers, so a step allocates no arrays.
        count = profile.sensor_count
        self._duty = np.zeros((2, 1))
        self._sensors = np.zeros((1, count), bool)
        self._markers = np.zeros((1, 2), bool)
        self._bit_weights = np.uint64(1) << np.arange(count, dtype=np.uint64)
        self._truth32 = np.zeros(5, np.float32)

    def open(self) -> DeviceInfo:
        self.sim = BatchSim(self.profile, self.track, n=1, seed=0, model=self.model)
        # one throwaway step loads the compiled kernels now, not at the first
        # real-time tick (loading them takes tens of milliseconds)
        self._step(0.0, 0.0)
        return self.info

    def start_episode(self, reverse: bool, seed: int) -> SensorFrame:
        sim = self._require_open()
        sim.reseed(0, seed)
        self.seq = 0
        r = sim.reset(np.ones(1, bool), np.array([reverse]))
        return self._frame(r.sensors[0], r.markers[0])

    def exchange(self, command: MotorCommand) -> SensorFrame:
        self.seq += 1
        self._step(command.left, command.right)
        return self._frame(self._sensors[0], self._markers[0])

    def stop(self) -> None:
        # the robot is held still: wheels and, under the dynamics, the body too
        if self.sim is not None:
            state = self.sim.state
            for v in (
                state.w_left,
                state.w_right,
                state.vx,
                state.vy,
                state.omega,
                state.ax,
                state.ay,
            ):
                v[:] = 0.0

    def close(self) -> None:
        self.sim = None

    def _require_open(self) -> BatchSim:
        if self.sim is None:
            raise RuntimeError("SimDevice used before open()")
        return self.sim

    def _step(self, left: float, right: float) -> None:
        """BatchSim.step for robot 0, into this device's own buffers."""
        sim = self._require_open()
        self._duty[0, 0], self._duty[1, 0] = left, right
        physics.step_all(
            sim.params, sim.state, self._duty[0], self._duty[1], self._sensors, self._markers
        )

    def _frame(self, sensors: np.ndarray, markers: np.ndarray) -> SensorFrame:
        # Time and ground truth at the wire's precision (microseconds, float32),
        # so that this device and the emulator behind a wire agree exactly.
        sim = self._require_open()
        s = sim.state
        t32 = self._truth32
        t32[:] = (s.x[0], s.y[0], s.heading[0], s.progress[0], s.off_track[0])
        truth = GroundTruth(*t32.tolist())
        t_s = round(float(s.t[0]) * 1e6) / 1e6
        mask = int(np.dot(sensors, self._bit_weights))
        return SensorFrame(self.seq, t_s, mask, int(markers[0]) | (int(markers[1]) << 1), truth)
