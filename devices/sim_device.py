"""The in-process simulator as a device: a BatchSim of one robot."""
from __future__ import annotations

import numpy as np

from devices.device import Device, DeviceInfo, GroundTruth, MotorCommand, SensorFrame, pack_sensors
from devices.robot import RobotProfile
from devices.sim.batch import BatchReading, BatchSim
from devices.tracks import Track


class SimDevice(Device):
    def __init__(self, profile: RobotProfile, track: Track, model: str | None = None) -> None:
        self.profile, self.track, self.model = profile, track, model
        self.info = DeviceInfo("sim", f"simulator ({model or profile.kinematics} kinematics,"
                                      f" robot '{profile.name}', track '{track.name}')",
                               profile.sensor_count, profile.ts_s, ground_truth=True)
        self.sim: BatchSim | None = None
        self.seq = 0

    def open(self) -> DeviceInfo:
        self.sim = BatchSim(self.profile, self.track, n=1, seed=0, model=self.model)
        # one throwaway step loads the compiled kernels now, not at the first
        # real-time tick (loading them takes tens of milliseconds)
        self.sim.step(np.zeros(1), np.zeros(1))
        return self.info

    def start_episode(self, reverse: bool, seed: int) -> SensorFrame:
        sim = self._require_open()
        sim.reseed(0, seed)
        self.seq = 0
        return self._frame(sim.reset(np.ones(1, bool), np.array([reverse])))

    def exchange(self, command: MotorCommand) -> SensorFrame:
        sim = self._require_open()
        self.seq += 1
        return self._frame(sim.step(np.array([command.left]), np.array([command.right])))

    def stop(self) -> None:
        if self.sim is not None:
            self.sim.w_left[:] = 0.0
            self.sim.w_right[:] = 0.0

    def close(self) -> None:
        self.sim = None

    def _require_open(self) -> BatchSim:
        if self.sim is None:
            raise RuntimeError("SimDevice used before open()")
        return self.sim

    def _frame(self, r: BatchReading) -> SensorFrame:
        # Time and ground truth at the wire's precision (microseconds, float32),
        # so that this device and the emulator behind a wire agree exactly.
        markers = int(r.markers[0, 0]) | (int(r.markers[0, 1]) << 1)
        f32 = lambda a: float(np.float32(a[0]))  # noqa: E731
        truth = GroundTruth(f32(r.x), f32(r.y), f32(r.heading), f32(r.progress_m), f32(r.off_track_m))
        t_s = round(float(r.t_s[0]) * 1e6) / 1e6
        return SensorFrame(self.seq, t_s, pack_sensors(r.sensors[0]), markers, truth)
