"""What the controller panel chooses: P or PD with its gains, or a learner
with its training parameters and its agent (trained here or loaded from a
file). Everything is built by the functions the command line uses."""

from __future__ import annotations

from pathlib import Path

from hil.controllers.pd import PD_DEFAULTS
from hil.controllers.q_agent import QController
from hil.errors import UsageError
from hil.files import check_writable
from hil.learning.agent_file import Agent, AgentFileError, load_agent, save_agent
from hil.learning.curves import EpisodeLog, write_curve
from hil.learning.learners import LEARNERS, LearnerConfig
from hil.options import setup

BASELINE_KINDS = ("p", "pd")
KINDS = BASELINE_KINDS + tuple(LEARNERS)


def parse_number(
    text: str, what: str, low: float | None = None, whole: bool = False
) -> float | int:
    """A number typed into a field, or a UsageError naming the field."""
    try:
        value = int(text) if whole else float(text)
    except ValueError:
        kind = "a whole number" if whole else "a number"
        raise UsageError(f"{what} '{text}': expected {kind}") from None
    if low is not None and value < low:
        raise UsageError(f"{what} {value:g}: expected at least {low:g}")
    return value


class ControllerChoice:
    """`kind` is what `e` evaluates; `learner_name` what `t` trains (the
    chosen learner, or --learner while P or PD is chosen)."""

    def __init__(
        self,
        kind: str = "pd",
        learner_name: str = "sa-mimo",
        episodes: int = 2000,
        gains: dict | None = None,
    ) -> None:
        if kind not in KINDS:
            raise UsageError(f"unknown controller '{kind}' (expected one of {', '.join(KINDS)})")
        self.kind = kind
        self.learner_name = kind if kind in LEARNERS else learner_name
        self.gains = {**PD_DEFAULTS, **(gains or {})}  # base, kp, kd
        self.episodes = episodes
        self.epsilon: float | None = None  # None: the learner's default
        self.beta: float | None = None
        self.agent: Agent | None = None
        self.agent_label = ""  # where the agent came from
        self.agent_path: Path | None = None  # its file, once loaded or saved
        self.curve: EpisodeLog | None = None  # its learning curve, when trained here
        self.curve_directions = ("", "")

    def choose(self, kind: str) -> None:
        if kind not in KINDS:
            raise UsageError(f"unknown controller '{kind}' (expected one of {', '.join(KINDS)})")
        self.kind = kind
        if kind in LEARNERS:
            self.learner_name = kind

    # -- what runs -------------------------------------------------------------
    @property
    def evaluates_agent(self) -> bool:
        return self.kind in LEARNERS

    def controller(self, profile):
        """The controller `e` evaluates: P or PD built (and its gains checked)
        as hil eval --base --kp --kd builds it, or the agent."""
        if self.kind in BASELINE_KINDS:
            gains = {k: v for k, v in self.gains.items() if k != "kd" or self.kind == "pd"}
            return setup.controller(self.kind, profile, **gains, prefix="")
        if self.agent is None or self.agent.config.name != self.kind:
            raise UsageError(f"no {self.kind} agent yet: train one (t) or load an agent file")
        return QController(self.agent, label=self.agent_label or self.kind)

    def learner_config(self) -> LearnerConfig:
        """What `t` trains, with the parameters set in the panel."""
        # only the field the chosen learner uses: one left set from another choice is not a mistake
        if self.learner_name == "eps-miso":
            return setup.learner(self.learner_name, prefix="", epsilon=self.epsilon)
        return setup.learner(self.learner_name, prefix="", beta=self.beta)

    # -- agent files -----------------------------------------------------------
    def adopt(
        self,
        agent: Agent,
        label: str,
        curve: EpisodeLog | None = None,
        directions: tuple[str, str] = ("", ""),
    ) -> None:
        """Take an agent as the chosen controller; `curve` and `directions`
        (the track's two direction labels) when it was trained here."""
        self.agent, self.agent_label, self.curve = agent, label, curve
        self.curve_directions = directions
        self.agent_path = None
        self.choose(agent.config.name)

    def load(self, path: str) -> None:
        """Load an agent file as hil eval --controller FILE does; the agent's
        learner becomes the chosen controller."""
        if not path.strip():
            raise UsageError("type the path of an agent file (.npz) to load")
        try:
            agent = load_agent(path.strip())
        except AgentFileError as exc:
            raise UsageError(str(exc)) from None
        self.adopt(agent, Path(path.strip()).name)
        self.agent_path = Path(path.strip())

    def save(self, path_text: str, overwrite: bool) -> list[Path]:
        """Write the agent (and its learning curve, when trained here) as
        hil train does: atomically, never over a file unless asked to."""
        if self.agent is None:
            raise UsageError("no agent to save: train one (t) or load one first")
        path = Path(path_text.strip())
        if path.suffix != ".npz":
            raise UsageError(f"{path}: agent files end in .npz")
        paths = [path] + ([path.with_suffix(".csv")] if self.curve is not None else [])
        for p in paths:
            check_writable(p, overwrite, hint="tick 'overwrite' to replace it")
        save_agent(self.agent, path)
        if self.curve is not None:
            write_curve(self.curve, paths[1], self.curve_directions)
        self.agent_path, self.agent_label = path, path.name
        return paths
