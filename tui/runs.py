"""The worker threads that drive the bench's runs: connecting, an
evaluation (`hil eval`'s five tries), a training on the batched simulator
(`hil train`'s run) and one on a robot (`hil train --device`'s). They run
off the screen's thread and tell the screen what happens only by messages
(tui/messages.py; Textual's post_message is thread-safe): the frames and
the tries to the Run tab, the training's reports to the Train tab, and the
run's state, the link and the log up to the app. BenchApp's half that runs;
the other half (tui/app.py) is the screen and the keys."""

from __future__ import annotations

import threading
from pathlib import Path

from textual import work
from textual.message import Message

from devices.device import DeviceError
from devices.transports.paced import Paced
from hil import first_run
from hil.errors import UsageError
from hil.eval.tries import JudgeError, evaluate_on_device
from hil.learning.encoding import StateEncoder
from hil.options.log import close_log
from hil.rules import DEVICE_ENDS
from hil.run_log import RunLog
from hil.train import run as training_run
from hil.train.on_device import ABORTED
from logs.recorder import RecorderError
from tui.calibration_panel import CalibrationPanel
from tui.connection import ConnectionView
from tui.controller_panel import ControllerPanel
from tui.messages import ConnectionChanged, LinkUpdated, RecordingUpdated, RunStatus
from tui.playback import Moment
from tui.readouts import Pacer, link_lines, recording_line
from tui.referee_dialog import SegmentsDialog
from tui.run_view import RunView
from tui.start_dialog import StartDialog
from tui.train_panel import TrainPanel
from tui.training_on_device import DeviceTrainingRun, describe


class StopRun(Exception):
    """Raised from the frame hook to end the run at the next frame."""


class RunWorkers:
    """The runs of BenchApp (mixed into it: the workers are the app's, as
    Textual's @work needs), with what each shows of itself."""

    def _connection_changed(self, view: ConnectionView) -> None:
        """The connection changed (on whichever thread): its line, and the
        link's counters, which start again with each connection."""
        self.post_message(ConnectionChanged(view))
        self.post_message(LinkUpdated(link_lines(self.connection.link_summary(), None)))

    def _tell(self, *messages: Message) -> None:
        """Post to the panel of the run going: in order, and what it does not
        handle (the run's state, the link, the log) bubbles up to the app."""
        for message in messages:
            self._channel.post_message(message)

    def _failed(self, exc: Exception) -> None:
        self._tell(RunStatus("error", str(exc)))

    def _show_recording(self) -> None:
        if self.recorder_factory is not None:  # else the line says "not recording" throughout
            self._tell(RecordingUpdated(self.recording_text()))

    def recording_text(self) -> str:
        """The log's line: the current or last run's log (its name, size and
        messages so far), else whether there will be one."""
        rec = self.recorder
        if rec is None:
            return "not recording" if self.recorder_factory is None else "no log yet"
        size = rec.size if rec.path is not None and rec.path.exists() else None
        return recording_line(rec.path, size, rec.messages, not rec.closed)

    def _show_moment(self, running: bool) -> None:
        """The newest frame, the link's counters (the loop's rate while an
        evaluation runs) and the log's size so far."""
        rate = self.rate.update(self.frames_seen) if running else None
        self._tell(
            RunView.FrameShown(self._moment),
            LinkUpdated(link_lines(self.connection.link_summary(), rate)),
        )
        self._show_recording()

    def _compiling(self, line: str) -> None:
        """The first run's compile, said in the status line until the run shows progress."""
        self._note = line
        self._tell(RunStatus(message=line))

    def _compiled(self) -> None:
        if self._note:
            self._tell(RunStatus(message="", replacing=self._note))
            self._note = ""

    @work(thread=True, exclusive=True, group="device")
    def run_connect(self, spec: str | None) -> None:
        """Connect to `spec`, or disconnect (None); blocking, so off the screen's thread."""
        if spec is None:
            self.connection.disconnect()
            said = "disconnected"
        elif self.connection.connect(spec):
            said = f"connected to {spec}"
        else:
            said = f"cannot connect to {spec}"
        self.post_message(RunStatus(message=said))

    @work(thread=True, exclusive=True, group="run")
    def run_training(self, config, episodes: int) -> None:
        try:
            with first_run.announcing(first_run.TRAINER, self._compiling):
                self._train(config, episodes)
        except RecorderError as exc:  # the log failed (disk full, ...): say so, stay up
            self._failed(exc)

    @work(thread=True, exclusive=True, group="run")
    def run_device_training(self, spec: str | None) -> None:
        try:
            with first_run.announcing(first_run.SIMULATOR, self._compiling):
                self._train_on_device(spec)
        except RecorderError as exc:
            self._failed(exc)

    @work(thread=True, exclusive=True, group="run")
    def run_evaluation(self, controller, spec: str | None, agent_file: Path | None) -> None:
        try:
            with first_run.announcing(first_run.SIMULATOR, self._compiling):
                self._evaluate(controller, spec, agent_file)
        except RecorderError as exc:
            self._failed(exc)

    def _open_log(self, what: str):
        """The run's recorder (None: not recording), shown as it opens."""
        recorder = self.recorder = self.recorder_factory(what) if self.recorder_factory else None
        self._show_recording()
        return recorder

    def _train(self, config, episodes: int) -> None:
        """hil train's training run, one agent, reporting ten times a second,
        recorded as hil train records it."""
        encoder = StateEncoder.for_profile(self.profile)
        try:
            recorder = self._open_log(f"{config.name}-{self.train_track.name}")
        except UsageError as exc:  # the log cannot be written (--log exists, ...)
            self._failed(exc)
            return
        trainer = training_run.make_trainer(
            self.profile,
            self.train_track,
            [config],
            [self.seed],
            episodes,
            encoder,
            training_run.DEFAULT_LOG_FRAMES if recorder is not None else None,
        )

        # shown at most ten times a second, whatever the rate of reports: the
        # trainer shortens its chunks when the lock was held from it, and a
        # screen that worked at each report would then hold it more often
        shown, last = Pacer(0.1), []

        def show(p) -> None:
            self._tell(TrainPanel.Progressed(p, trainer.curve(0).score.tolist()))
            self._show_recording()

        def progress(p) -> None:
            if self.stop_event.is_set():
                raise StopRun
            self._compiled()
            last[:] = [p]
            if shown.due():
                show(p)

        try:
            outcome = training_run.train(
                trainer,
                recorder,
                progress,
                report_every_s=0.1,
                stop=(StopRun,),
                say=self._compiling,
            )
            meta = training_run.agent_meta(
                self.profile, self.train_track, encoder, episodes, outcome.interrupted, "hil tui"
            )
            label = f"{config.name}-trained"
            agent = trainer.agent(0, meta)
            if recorder is not None:
                training_run.attach_agent(recorder, f"{label}.npz", agent)
        finally:
            close_log(recorder)
            if last:  # the last report, shown or not, and the log as closed
                show(last[0])
            else:
                self._show_recording()
        done = int(trainer.agents.episode[0])
        labels = (self.train_track.direction_label(False), self.train_track.direction_label(True))
        self.choice.adopt(agent, label, trainer.curve(0), labels)
        self.controller_panel.post_message(ControllerPanel.Adopted())
        self._tell(
            RunStatus(
                "stopped" if outcome.interrupted else "trained",
                f"{config.name}: {done} episodes on {self.train_track.name};"
                f" e evaluates it, save writes it" + "".join(f"; {w}" for w in outcome.warnings),
            )
        )

    def _train_on_device(self, spec: str | None) -> None:
        """hil train --device's run on the connected device (connecting to
        `spec` first), recorded as it records, until done, paused or stopped."""
        conn, run = self.connection, self.device_run
        if spec is not None and not conn.connect(spec):
            self._tell(RunStatus("error", conn.message))
            return
        self._tell(TrainPanel.TrainingOn(conn.where or ""))
        recorder = run_log = None
        done = False
        try:
            recorder = self._open_log(f"{run.config.name}-{self.track.name}")
            if recorder is not None:
                run_log = RunLog(recorder)
                conn.set_tap(run_log.wire)
            ask = self._ask_start if conn.info.operator else None
            done = run.run(
                conn.device,
                conn.spec,
                self.judge,
                run_log,
                ask,
                self._on_frame_trained,
                self.stop_event,
                self._on_attempt,
            )
        except (DeviceError, UsageError, JudgeError, ValueError) as exc:
            self._failed(exc)
            return
        finally:
            self._close_log(recorder, run_log)
            self._show_moment(running=False)
        if run.training.done:
            self.choice.adopt(
                run.agent(),
                f"{run.config.name}-on-device",
                run.training.curve(),
                run.training.labels,
            )
            self.controller_panel.post_message(ControllerPanel.Adopted())
        self._tell(self._device_training_ended(run, done))

    def _device_training_ended(self, run: DeviceTrainingRun, done: bool) -> RunStatus:
        last = run.last
        if last is not None and not last.learned and last.result.end != ABORTED:
            self.connection.lost(last.result.detail)
            return RunStatus("error", f"link lost: {last.result.detail}")
        if done:
            return RunStatus(
                "trained",
                f"{run.config.name}: {run.training.done} episodes on {self.connection.spec};"
                f" agent {run.checkpoint}; e evaluates it",
            )
        if self.stop_event.is_set():  # the message says which key stopped it
            resume = f"; p resumes from {run.checkpoint}" if run.resumable else ""
            return RunStatus("stopped", suffix=resume)
        return RunStatus(
            "paused", f"paused after {run.training.done} episodes; p resumes from {run.checkpoint}"
        )

    def _close_log(self, recorder, run_log) -> None:
        """Untap the link and close the run's log; a log of no episode is removed."""
        self.connection.set_tap(None)
        discard = run_log is not None and run_log.episode == 0
        close_log(recorder, discard)
        if discard:
            self.recorder = None
        self._show_recording()

    def _on_frame_trained(self, frame, command, state, reward) -> None:
        self.frames_seen += 1
        if self._note:
            self._compiled()
        run = self.device_run
        self._moment = Moment(
            frame, command, run.training.done + 1, int(state.segments[0]), float(state.t[0]), reward
        )
        if self._pacer.due():
            self._show_moment(running=False)

    def _on_attempt(self, attempt) -> None:
        run = self.device_run
        self._tell(TrainPanel.Progressed(run.progress, run.curve))
        if not attempt.learned and not run.pause.is_set() and not self.stop_event.is_set():
            self._tell(RunStatus(message=describe(attempt)))

    def _ask_start(self, episode: int, direction: str) -> bool:
        """The operator's start, as a dialog; the training's thread waits
        for it (a stop ends the wait; Escape pauses)."""
        answered, go = self._ask(StartDialog(episode, self.choice.episodes, direction))
        if answered and not go:
            self.device_run.pause.set()
        return bool(answered and go)

    def _evaluate(self, controller, spec: str | None, agent_file: Path | None) -> None:
        conn = self.connection
        if spec is not None and not conn.connect(spec):
            self._tell(RunStatus("error", conn.message))
            return
        recorder = run_log = None
        device = conn.device
        if conn.spec == "sim" and self.speed != float("inf"):
            device = Paced(device, self.speed)  # the simulator at a pace to be watched
        try:
            recorder = self._open_log(f"{controller.name}-{self.track.name}")
            if recorder is not None:
                run_log = RunLog(recorder)
                conn.set_tap(run_log.wire)
            evaluate_on_device(
                device,
                controller,
                self.profile,
                self.track,
                self.tries,
                self.seed,
                self.judge,
                run_log,
                conn.spec,
                agent_file,
                self._on_try,
                self._on_frame,
                self._ask_segments,
            )
            ended = RunStatus("done")
        except StopRun:
            ended = RunStatus("stopped")
        except (DeviceError, UsageError, JudgeError, ValueError) as exc:
            ended = RunStatus("error", str(exc))
        finally:
            self._close_log(recorder, run_log)
        if (
            ended.state == "done"
            and recorder is not None
            and conn.spec != "sim"
            and getattr(controller, "name", "") in ("p", "pd")
        ):
            # a P or PD run on the robot: what the calibration panel fits to
            self.panel(CalibrationPanel).post_message(CalibrationPanel.LogRecorded(recorder.path))
        lost = [r for r in self.results if r.end in DEVICE_ENDS]
        if lost:
            conn.lost(lost[0].detail)
            ended = RunStatus("error", f"{lost[0].end}: {lost[0].detail}")
        self._show_moment(running=False)
        self._tell(ended)

    def _on_frame(self, frame, command, state, reward) -> None:
        if self.stop_event.is_set():
            raise StopRun
        self.frames_seen += 1
        if self._note:
            self._compiled()
        episode = self._moment.episode + (command is None)
        self._moment = Moment(
            frame, command, episode, int(state.segments[0]), float(state.t[0]), reward
        )
        if self._pacer.due():
            self._show_moment(running=True)

    def _ask_segments(self, k: int, result) -> int:
        """The operator judge's question, as a dialog; the evaluation's thread
        waits for the answer (a stop ends the wait and the run)."""
        answered, segments = self._ask(SegmentsDialog(k, result, len(self.track.segments)))
        if not answered:
            raise StopRun
        return segments

    def _ask(self, dialog) -> tuple[bool, object]:
        """Show `dialog` from a worker thread and wait for its answer:
        (True, answer), or (False, None) once a stop closes it unanswered."""
        answer: list = []
        given = threading.Event()

        def take(value) -> None:
            answer.append(value)
            given.set()

        self.call_from_thread(self.push_screen, dialog, take)
        while not given.wait(0.1):
            if self.stop_event.is_set():
                self.call_from_thread(self.pop_screen)
                return False, None
        return True, answer[0]

    def _on_try(self, k: int, result) -> None:
        self.results.append(result)
        self._tell(RunView.TryEnded(k, result))
        if len(self.results) == self.tries:
            best = max(range(len(self.results)), key=lambda i: self.results[i].score)
            self._tell(
                RunStatus(message=f"best score {self.results[best].score:.2f} (try {best + 1}) ★")
            )
        if result.end in DEVICE_ENDS:  # the next tries would only wait for a dead link
            raise StopRun
