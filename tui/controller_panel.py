"""The controller panel: P, PD or a learner, its parameters, and the agent
file to load or save. The fields are read into a ControllerChoice when an
action needs them, so a bad field is reported by the action that used it.
What the choice is shows as the panel's reactive `agent_line`; each change
of the choice is posted up (Changed) for the Train tab's line."""

from __future__ import annotations

from textual.app import ComposeResult
from textual.containers import Horizontal, VerticalScroll
from textual.message import Message
from textual.reactive import var
from textual.widgets import Button, Checkbox, Input, Label, Select

from hil.learning.learners import LEARNERS
from hil.options.setup import check_learning
from tui.controller_choice import KINDS, ControllerChoice, parse_number
from tui.readout import Readout
from tui.readouts import escape

KIND_LABELS = {
    "p": "P (proportional)",
    "pd": "PD",
    "eps-miso": "eps-miso (learner)",
    "sa-miso": "sa-miso (learner)",
    "sa-mimo": "sa-mimo (learner)",
}


def _field(label: str, value: str, field_id: str, placeholder: str = "") -> ComposeResult:
    yield Label(label, classes="label")
    yield Input(value, placeholder=placeholder, compact=True, id=field_id, classes="number")


def agent_line(c: ControllerChoice) -> str:
    """What `e` evaluates, and the agent there is (or what `t` trains)."""
    agent = (
        f"agent: {c.agent.config.name} ({c.agent_label}, seed {c.agent.seed})"
        if c.agent is not None
        else f"no agent yet: t trains {c.learner_name}"
    )
    what = f"e evaluates {c.kind}{' (its agent)' if c.evaluates_agent else ''}"
    return f"{what}\n{escape(agent)}"


class ControllerPanel(VerticalScroll):
    agent_line: var[str] = var("")

    class Changed(Message):
        """The choice changed: what `t` trains, and for how many episodes."""

        def __init__(self, learner: str, episodes: int) -> None:
            super().__init__()
            self.learner, self.episodes = learner, episodes

    class Adopted(Message):
        """A training ended: its agent is the choice now (ControllerChoice.adopt)."""

    def __init__(self, choice: ControllerChoice, **kwargs) -> None:
        super().__init__(**kwargs)
        self.choice = choice

    def compose(self) -> ComposeResult:
        c = self.choice
        defaults = LEARNERS[c.learner_name]
        with Horizontal(classes="row"):
            yield Label("controller", classes="label")
            yield Select(
                [(KIND_LABELS[k], k) for k in KINDS],
                value=c.kind,
                allow_blank=False,
                type_to_search=False,
                compact=True,
                id="controller-kind",
            )
        with Horizontal(classes="row"):
            yield from _field("base", f"{c.gains['base']:g}", "base")
            yield from _field("kp", f"{c.gains['kp']:g}", "kp")
            yield from _field("kd (PD)", f"{c.gains['kd']:g}", "kd")
        with Horizontal(classes="row"):
            yield from _field("episodes", str(c.episodes), "episodes")
            yield from _field("epsilon", "", "epsilon", f"{defaults.epsilon:g}")
            yield from _field("beta (SA)", "", "beta", f"{defaults.beta:g}")
        with Horizontal(classes="row"):
            yield Label("agent file", classes="label")
            yield Input(
                str(c.agent_path or ""), placeholder="AGENT.npz", compact=True, id="agent-path"
            )
            yield Button("load", id="load", compact=True)
            yield Button("save", id="save", compact=True)
            yield Checkbox("overwrite", id="overwrite", compact=True)
        yield Readout(id="agent-status", classes="detail").data_bind(
            text=ControllerPanel.agent_line
        )

    def on_mount(self) -> None:
        self.show_choice()

    def on_select_changed(self, event: Select.Changed) -> None:
        if event.select.id == "controller-kind":
            self.choice.choose(str(event.value))
            self.show_choice()

    def on_controller_panel_adopted(self, message: Adopted) -> None:
        message.stop()
        self.show_kind(self.choice.kind)
        self.show_choice()

    def show_choice(self) -> None:
        """Show what the choice is now, here and (posted up) in the Train tab."""
        self.agent_line = agent_line(self.choice)
        self.post_message(self.Changed(self.choice.learner_name, self.choice.episodes))

    def read_into(self, choice: ControllerChoice) -> None:
        """Copy the fields into `choice`; a UsageError names a bad field."""
        value = {i.id: i.value.strip() for i in self.query(Input)}
        try:
            choice.choose(str(self.query_one("#controller-kind", Select).value))
            choice.gains = {name: parse_number(value[name], name) for name in ("base", "kp", "kd")}
            choice.episodes = parse_number(value["episodes"], "episodes", low=1, whole=True)
            for name in ("epsilon", "beta"):  # empty: the learner's default
                number = parse_number(value[name], name) if value[name] else None
                check_learning(name, number, prefix="")  # the ranges of hil train's options
                setattr(choice, name, number)
        finally:  # what was read, even up to a bad field
            self.show_choice()

    @property
    def agent_file(self) -> str:
        return self.query_one("#agent-path", Input).value

    @property
    def overwrite(self) -> bool:
        return self.query_one("#overwrite", Checkbox).value

    def show_kind(self, kind: str) -> None:
        self.query_one("#controller-kind", Select).value = kind
