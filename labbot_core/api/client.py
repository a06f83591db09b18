"""The one client interface to the robot, and its in-process implementation.

The console and the command line talk to the robot only through
:class:`RobotClient`. Two implementations: :class:`InProcessClient` on a
:class:`~labbot_core.api.robot.Robot` in the same process (the embedded
simulated lab of ``labbot console --sim`` and the tests), and the remote
client of the daemon's protocol (``labbot_core.server``). Every method takes
and returns plain JSON values (dicts, lists, strings, numbers), so both
behave the same; errors are :class:`~labbot_core.errors.LabBotError`\\ s
(a refusal is :class:`~labbot_core.api.robot.FunctionRefused` with the
unmet attributes).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Iterable, Mapping
from typing import Any

from labbot_core.api.robot import Robot
from labbot_core.errors import InputError
from labbot_core.events import Subscription

__all__ = ["EventStream", "InProcessClient", "RobotClient"]


class EventStream(ABC):
    """Events as they happen: ``get`` waits (wall seconds) and returns an event dict."""

    @abstractmethod
    def get(self, timeout: float | None = None) -> dict[str, Any] | None: ...

    @abstractmethod
    def close(self) -> None: ...


class RobotClient(ABC):
    """Everything an operator or the process control system can ask of the robot."""

    #: who the robot records as asking (the client's name)
    who: str = "operator"

    # functions and jobs
    @abstractmethod
    def functions(self) -> list[dict[str, Any]]:
        """Each function: name, allowed, unmet [{attribute, required, current}], reason."""

    @abstractmethod
    def call(self, function: str, request_id: str | None = None) -> dict[str, Any]:
        """Start a function; returns its job. A retried request id returns the same job."""

    @abstractmethod
    def sequence(self, request_id: str | None = None) -> dict[str, Any]:
        """Start the whole sample sequence; returns its job."""

    @abstractmethod
    def job(self, job_id: str) -> dict[str, Any]: ...

    # script control
    @abstractmethod
    def pause(self) -> None: ...

    @abstractmethod
    def resume(self) -> None: ...

    @abstractmethod
    def step(self) -> None: ...

    @abstractmethod
    def abort(self) -> None: ...

    @abstractmethod
    def set_breakpoint(self, file: str, line: int) -> None: ...

    @abstractmethod
    def clear_breakpoint(self, file: str, line: int) -> None: ...

    # operator
    @abstractmethod
    def acknowledge(self) -> None:
        """Resume after an obstacle stop (refused while the protective field is occupied)."""

    @abstractmethod
    def confirm_state(self, values: Mapping[str, str]) -> None:
        """State the physical state of attributes that became unknown."""

    @abstractmethod
    def restock(self, counts: Mapping[str, int]) -> dict[str, Any]: ...

    # reading
    @abstractmethod
    def status(self) -> dict[str, Any]:
        """Pose, localization, motion, script position, attributes, job, consumables."""

    @abstractmethod
    def attributes(self) -> dict[str, str]: ...

    def attribute_values(self) -> dict[str, list[str]]:
        """Each attribute and the values it may take (the state machine's attributes.txt).

        Concrete so that every implementation has it: read through
        :meth:`script_source`; an implementation may answer more directly.
        """
        from labbot_core.statemachine.tables import parse_attributes

        attrs, problems = parse_attributes(self.script_source("attributes.txt"),
                                           "attributes.txt")
        if problems:
            raise InputError(problems)
        return {name: list(a.values) for name, a in attrs.items()}

    @abstractmethod
    def samples(self, since: float | None = None) -> list[dict[str, Any]]: ...

    @abstractmethod
    def script_source(self, name: str) -> str: ...

    @abstractmethod
    def map_text(self) -> str:
        """The lab map's TOML (to draw it)."""

    @abstractmethod
    def subscribe(self, kinds: Iterable[str] | None = None) -> EventStream: ...

    @abstractmethod
    def close(self) -> None:
        """Let go of the robot (the in-process one is stopped too)."""


class _QueueStream(EventStream):
    def __init__(self, sub: Subscription) -> None:
        self._sub = sub

    def get(self, timeout: float | None = None) -> dict[str, Any] | None:
        ev = self._sub.get(timeout)
        return ev.to_dict() if ev is not None else None

    def close(self) -> None:
        self._sub.close()


class InProcessClient(RobotClient):
    """The client interface on a robot in this process."""

    def __init__(self, robot: Robot, who: str = "operator", owns: bool = True) -> None:
        self.robot = robot
        self.who = who
        self._owns = owns

    def functions(self) -> list[dict[str, Any]]:
        return [f.to_dict() for f in self.robot.functions()]

    def call(self, function: str, request_id: str | None = None) -> dict[str, Any]:
        return self.robot.call(function, who=self.who, request_id=request_id).to_dict()

    def sequence(self, request_id: str | None = None) -> dict[str, Any]:
        return self.robot.sequence(who=self.who, request_id=request_id).to_dict()

    def job(self, job_id: str) -> dict[str, Any]:
        return self.robot.job(job_id).to_dict()

    def pause(self) -> None:
        self.robot.pause()

    def resume(self) -> None:
        self.robot.resume()

    def step(self) -> None:
        self.robot.step()

    def abort(self) -> None:
        self.robot.abort(self.who)

    def set_breakpoint(self, file: str, line: int) -> None:
        self.robot.set_breakpoint(file, line)

    def clear_breakpoint(self, file: str, line: int) -> None:
        self.robot.clear_breakpoint(file, line)

    def acknowledge(self) -> None:
        self.robot.acknowledge(self.who)

    def confirm_state(self, values: Mapping[str, str]) -> None:
        self.robot.confirm_state(values, self.who)

    def restock(self, counts: Mapping[str, int]) -> dict[str, Any]:
        return self.robot.restock(counts, self.who)

    def status(self) -> dict[str, Any]:
        return self.robot.status()

    def attributes(self) -> dict[str, str]:
        return self.robot.attributes()

    def attribute_values(self) -> dict[str, list[str]]:
        return self.robot.attribute_values()

    def samples(self, since: float | None = None) -> list[dict[str, Any]]:
        return self.robot.samples(since)

    def script_source(self, name: str) -> str:
        return self.robot.script_source(name)

    def map_text(self) -> str:
        return self.robot.map_text()

    def subscribe(self, kinds: Iterable[str] | None = None) -> EventStream:
        return _QueueStream(self.robot.subscribe(kinds))

    def close(self) -> None:
        if self._owns:
            self.robot.close()
