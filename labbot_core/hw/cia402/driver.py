"""The wheel drives: two CiA 402 drives in Profiled Velocity mode on CAN.

They are the paper's drive wheels and odometers (section II): the measured
wheel angular velocities are the ``wR, wL`` of the EKF's measurement vector.

:class:`Cia402Drive` is the :class:`~labbot_core.hw.drive.Drive` of the
platform. It runs entirely on the clock's thread, on any
:class:`~labbot_core.hw.cantransport.CanTransport`: canopen on python-can in
real time, the scheduler bus in accelerated runs. The setup (the SDO writes
of :func:`~labbot_core.hw.cia402.setup.setup_plan`) goes through the
transport's SDO client; everything cyclic is our own codec
(:mod:`~labbot_core.hw.cia402.frames`, :mod:`~labbot_core.hw.cia402.statemachine`).

Every ``cycle`` the host sends each drive its RPDO (controlword, target
velocity) and then a SYNC; each drive applies its RPDO and answers with its
TPDO (statusword, velocity actual value) sampled at that SYNC, so both wheels
are measured at the same instant. A :class:`WheelSpeeds` is delivered once
both TPDOs of a SYNC are in: ``t`` is the clock time the SYNC was sent; each
value is the drive's mean velocity over the cycle before it (encoder
increments counted between SYNCs).

Supervision, both directions (CiA 301 heartbeat, CiA 402 communication
timeout): the drives produce a heartbeat every ``heartbeat_period`` and this
driver consumes it; a heartbeat missing for ``heartbeat_timeout``, TPDOs
missing for ``tpdo_timeout_cycles`` cycles, or a drive reporting another NMT
state than OPERATIONAL sets the state LOST and publishes ``drive_lost``.
Silence is counted in the host's own time: where the host's cycle ran late (the
process stalled: a garbage collection, a loaded machine), the lateness is not
charged to the drives, as a drive cannot answer a SYNC the host has not sent.
The host produces its own heartbeat (node ``host_node``), which the drives
consume, and each drive watches its RPDO deadline (``command_timeout``): when
commands stop arriving a drive stops its wheel by itself (0x6007). A drive
leaving OPERATION ENABLED on its own sets FAULT and publishes
``drive_fault``. After LOST or FAULT both drives get zero velocity and a quick
stop; :meth:`start` brings them up again (with a fault reset if needed).

Power save on the charger (:meth:`sleep`, :meth:`wake`), so the bus goes
silent: the stop sequence (zero velocity, standstill, SWITCH ON DISABLED,
NMT PRE-OPERATIONAL: no SYNC, no PDOs), then by SDO on each drive the
producer heartbeat time 0x1017 := 0 and the consumer heartbeat time of the
host 0x1016:1 := 0 (CiA 301: zero disables either), and the host's own
heartbeat stops; the host's supervision is off with the cycle. The drives
keep their configuration in PRE-OPERATIONAL, so :meth:`wake` starts the
host heartbeat, restores 0x1017 and 0x1016:1 from the setup plan, checks the
mode display (a drive that lost its configuration, say power-cycled, gets the
whole setup plan), then runs the start sequence's NMT start and enable steps.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Coroutine, Sequence
from dataclasses import dataclass
from typing import Any

from labbot_core.config import Config
from labbot_core.errors import LabBotError
from labbot_core.events import EventBus
from labbot_core.hw.cantransport.base import CanTransport, SdoError
from labbot_core.hw.cia402 import objects as obj
from labbot_core.hw.cia402.frames import (
    COB_EMCY,
    COB_HEARTBEAT,
    COB_NMT,
    COB_RPDO1,
    COB_SYNC,
    COB_TPDO1,
    NMT_PRE_OPERATIONAL,
    NMT_START,
    NMT_STATES,
    PDO1,
    STATE_BOOTUP,
    STATE_OPERATIONAL,
    decode_emcy,
    heartbeat,
    nmt,
)
from labbot_core.hw.cia402.params import Cia402Params
from labbot_core.hw.cia402.setup import SdoWrite, setup_plan
from labbot_core.hw.cia402.statemachine import (
    CW_DISABLE_VOLTAGE,
    CW_ENABLE_OPERATION,
    CW_FAULT_RESET,
    CW_QUICK_STOP,
    CW_SHUTDOWN,
    CW_SWITCH_ON,
    SW_SPEED_ZERO,
    State,
    decode_statusword,
)
from labbot_core.hw.drive import CommandRefused, Drive, DriveState, WheelSpeeds
from labbot_core.timing import Clock, Future, Task, TimerHandle

__all__ = ["Cia402Drive", "DriveSequenceError"]

_BAD_STATES = (State.FAULT, State.FAULT_REACTION_ACTIVE)


class DriveSequenceError(LabBotError):
    """The start or stop sequence failed: the message names the drive, the step and why."""


@dataclass
class _Axis:
    """One wheel drive as the host sees it."""

    side: str
    node_id: int
    controlword: int = CW_DISABLE_VOLTAGE
    target: int = 0                      # increments/s
    statusword: int | None = None
    velocity: int = 0                    # increments/s, latest TPDO
    sample: int = -1                     # SYNC number of the latest TPDO
    last_tpdo: float = -math.inf
    last_heartbeat: float = -math.inf
    nmt_state: int | None = None
    heartbeat_watch: float | None = None  # clock time heartbeat supervision began
    tpdo_watch: float | None = None
    # the host's lateness (Cia402Drive.host_late) when each silence began
    late_at_heartbeat: float = 0.0
    late_at_tpdo: float = 0.0
    error_code: int = 0                  # latest EMCY

    @property
    def state(self) -> State:
        return State.UNKNOWN if self.statusword is None else decode_statusword(self.statusword)

    @property
    def label(self) -> str:
        return f"{self.side} drive (node {self.node_id})"

    def describe(self) -> str:
        if self.statusword is None:
            return "no statusword yet"
        text = f"statusword 0x{self.statusword:04X} ({self.state.value})"
        if self.error_code and self.state in _BAD_STATES:
            text += f", error code 0x{self.error_code:04X}"
        return text


@dataclass
class _Waiter:
    step: str
    axes: Sequence[_Axis]
    ready: Callable[[_Axis], bool]
    min_sample: int
    future: Future[None]
    timer: TimerHandle | None = None


class Cia402Drive(Drive):
    """Left and right CiA 402 wheel drives, Profiled Velocity mode, SYNC-cycled PDOs."""

    def __init__(self, clock: Clock, transport: CanTransport, *, left_node: int,
                 right_node: int, params: Cia402Params, events: EventBus | None = None,
                 name: str = "wheels") -> None:
        if left_node == right_node:
            raise ValueError(f"left and right drive share node ID {left_node}")
        super().__init__(name, clock, events)
        self.transport = transport
        self.params = params
        self.units = params.units
        self.max_wheel_speed = params.max_wheel_speed
        self.axes = (_Axis("left", left_node), _Axis("right", right_node))
        self._sync_count = 0
        self._sync_time = 0.0
        self._delivered = -1
        #: seconds the host's own cycle ran late in total; not charged to the drives
        self.host_late = 0.0
        self._supervised_at: float | None = None
        self._cycle_timer: TimerHandle | None = None
        self._heartbeat_timer: TimerHandle | None = None
        self._waiters: list[_Waiter] = []
        self._operational = False      # NMT start sent: the drives must stay OPERATIONAL
        self._stopping = False         # stop() runs: leaving OPERATION ENABLED is wanted
        self._task: Task[None] | None = None
        #: True between :meth:`sleep` and :meth:`wake` (heartbeats off, bus silent)
        self.asleep = False
        self._waking = False           # the start in progress is a wake (short setup)
        self._unsubscribe: list[Callable[[], None]] = []
        for axis in self.axes:
            n = axis.node_id
            self._unsubscribe += [
                transport.subscribe(COB_TPDO1 + n, lambda _c, d, t, a=axis: self._on_tpdo(a, d, t)),
                transport.subscribe(COB_HEARTBEAT + n,
                                    lambda _c, d, t, a=axis: self._on_heartbeat(a, d, t)),
                transport.subscribe(COB_EMCY + n, lambda _c, d, t, a=axis: self._on_emcy(a, d, t)),
            ]

    @classmethod
    def from_config(cls, clock: Clock, transport: CanTransport, config: Config,
                    events: EventBus | None = None) -> Cia402Drive:
        return cls(clock, transport, left_node=int(config["drive.left_node"]),
                   right_node=int(config["drive.right_node"]),
                   params=Cia402Params.from_config(config), events=events)

    # -- the Drive interface ------------------------------------------------
    def start(self) -> Future[None]:
        """Set both drives up and bring them to OPERATION ENABLED (state ENABLED).

        Fails with :class:`DriveSequenceError` naming the drive and the step.
        Already ENABLED (and not stopping): nothing to do.
        """
        if self.state is DriveState.ENABLED and not self._stopping and (
                self._task is None or self._task.done()):
            done: Future[None] = Future(self.clock)
            done.set_result(None)
            return done
        return self._run(self._starting(), "start")

    def stop(self) -> Future[None]:
        """Zero velocity, wait for standstill (quick stop if it does not come), disable voltage.

        Ends in state OFF; if a drive cannot confirm its safe state the future
        fails with :class:`DriveSequenceError` and the state stays LOST or FAULT.
        """
        return self._run(self._stop(), "stop")

    def sleep(self) -> Future[None]:
        """Power save: the stop sequence, then every heartbeat off (see the module docstring).

        Ends in state OFF with :attr:`asleep` set; fails with
        :class:`DriveSequenceError` naming the drive and the step.
        """
        return self._run(self._sleep(), "sleep")

    def wake(self) -> Future[None]:
        """Back from :meth:`sleep`: heartbeats restored, both drives OPERATION ENABLED."""
        if not self.asleep:
            return self.start()
        return self._run(self._wake(), "wake")

    def _command(self, left: float, right: float) -> None:
        if self._stopping:
            raise CommandRefused(f"{self.name}: drive is stopping")
        to_wire = self.units.to_wire
        self.axes[0].target = to_wire(left)
        self.axes[1].target = to_wire(right)

    def close(self) -> None:
        """Stop every timer and subscription (the drives stop on their own timeouts)."""
        if self._task is not None and not self._task.done():
            self._task.cancel()
        self._fail_waiters(DriveSequenceError(f"{self.name}: closed"))
        self._stop_cycle()
        self._stop_heartbeat()
        for fn in self._unsubscribe:
            fn()
        self._unsubscribe.clear()

    # -- sequences ----------------------------------------------------------
    def _run(self, coro: Coroutine[Any, Any, None], what: str) -> Future[None]:
        if self._task is not None and not self._task.done():
            self._task.cancel()
        self._fail_waiters(DriveSequenceError(f"{self.name}: {what} requested"))
        self._task = Task(self.clock, coro, name=f"{self.name}.{what}")
        return self._task

    async def _wake(self) -> None:
        self._waking = True
        await self._starting()

    async def _starting(self) -> None:
        try:
            await self._start()
            self.asleep = False
        except DriveSequenceError as exc:
            # a failed start leaves the drives quick-stopped and the state saying why
            self._safe_targets()
            if self.state is DriveState.STARTING:
                self.set_state(DriveState.FAULT, f"start failed: {exc}")
            raise
        finally:
            self._waking = False

    async def _start(self) -> None:
        p = self.params
        self._stopping = False
        self.set_state(DriveState.STARTING, "start requested")
        self._operational = False
        self._stop_cycle()
        for axis in self.axes:
            axis.heartbeat_watch = axis.tpdo_watch = None
            axis.statusword = None
            axis.controlword, axis.target = CW_DISABLE_VOLTAGE, 0
        if self._heartbeat_timer is None:
            self._heartbeat_timer = self.clock.call_every(
                p.heartbeat_period, self._send_heartbeat, first=self.clock.now())
        for axis in self.axes:   # PDOs off while the drives are set up
            self.transport.send(COB_NMT, nmt(NMT_PRE_OPERATIONAL, axis.node_id))
        configs = [Task(self.clock, self._configure(a), name=f"{self.name}.setup.{a.side}")
                   for a in self.axes]
        for task in configs:
            await task
        self._cycle_timer = self.clock.call_every(p.cycle, self._tick, first=self.clock.now())
        now = self.clock.now()
        for axis in self.axes:
            self.transport.send(COB_NMT, nmt(NMT_START, axis.node_id))
            axis.tpdo_watch = now
            axis.late_at_tpdo = self.host_late
        self._operational = True
        # controlword 0 (disable voltage) brings every state but FAULT to SWITCH ON DISABLED
        await self._until("disable voltage", self.axes, lambda a: a.state in (
            State.SWITCH_ON_DISABLED, State.FAULT, State.FAULT_REACTION_ACTIVE),
            "SWITCH ON DISABLED or FAULT")
        faulted = [a for a in self.axes if a.state in _BAD_STATES]
        if faulted:
            await self._until("fault reaction", faulted,
                              lambda a: a.state is not State.FAULT_REACTION_ACTIVE, "FAULT")
            for axis in faulted:
                axis.controlword = CW_FAULT_RESET
            await self._until("fault reset", faulted,
                              lambda a: a.state is State.SWITCH_ON_DISABLED,
                              "SWITCH ON DISABLED")
        await self._step("shutdown", CW_SHUTDOWN, State.READY_TO_SWITCH_ON)
        await self._step("switch on", CW_SWITCH_ON, State.SWITCHED_ON)
        await self._step("enable operation", CW_ENABLE_OPERATION, State.OPERATION_ENABLED)
        self.set_state(DriveState.ENABLED, "both drives OPERATION ENABLED")

    async def _configure(self, axis: _Axis) -> None:
        if self._waking:   # the drive kept its configuration: only the heartbeats back
            await self._write_all(axis, self._heartbeats_on(axis))
            raw = await self._sdo_read(axis, obj.MODES_DISPLAY, "modes of operation display")
            if int.from_bytes(raw[:1], "little", signed=True) == obj.MODE_PROFILED_VELOCITY:
                axis.heartbeat_watch = self.clock.now()
                axis.late_at_heartbeat = self.host_late
                return
            self.count("wake_full_setup")
        for write in setup_plan(axis.node_id, self.params):
            await self._sdo_write(axis, write)
        axis.heartbeat_watch = self.clock.now()
        axis.late_at_heartbeat = self.host_late
        raw = await self._sdo_read(axis, obj.MODES_DISPLAY, "modes of operation display")
        mode = int.from_bytes(raw[:1], "little", signed=True)
        if mode != obj.MODE_PROFILED_VELOCITY:
            raise DriveSequenceError(f"{axis.label}: modes of operation display is {mode}, not "
                                  f"{obj.MODE_PROFILED_VELOCITY} (profiled velocity)")

    async def _stop(self) -> None:
        p = self.params
        failures: list[str] = []
        self._stopping = True
        if self._cycle_timer is None:
            self._finish_stop(failures)
            return
        for axis in self.axes:
            axis.target = 0
        powered = [a for a in self.axes if a.state.powered]
        ramp = p.max_wheel_speed / min(p.profile_decel, p.quick_stop_decel)
        try:
            await self._until("zero velocity", powered,
                              lambda a: bool(a.statusword is not None
                                             and a.statusword & SW_SPEED_ZERO)
                              or not a.state.powered, "standstill", ramp + p.step_timeout)
        except DriveSequenceError as exc:
            # no standstill on the profile ramp: quick stop (its own ramp, then no torque)
            self.publish("drive_quick_stop", reason=str(exc))
            for axis in self.axes:
                axis.controlword = CW_QUICK_STOP
            try:
                await self._until("quick stop", self.axes, lambda a: not a.state.powered,
                                  "a state without torque", ramp + p.step_timeout)
            except DriveSequenceError as exc2:
                failures.append(str(exc2))
        for axis in self.axes:
            axis.controlword = CW_DISABLE_VOLTAGE
        try:
            await self._until("disable voltage", self.axes, lambda a: a.state in (
                State.SWITCH_ON_DISABLED, State.FAULT), "SWITCH ON DISABLED")
        except DriveSequenceError as exc:
            failures.append(str(exc))
        self._finish_stop(failures)

    async def _sleep(self) -> None:
        await self._stop()
        tasks = [Task(self.clock, self._write_all(a, self._heartbeats_off()),
                      name=f"{self.name}.sleep.{a.side}") for a in self.axes]
        for task in tasks:
            await task
        self._stop_heartbeat()
        self.asleep = True
        self.set_state(DriveState.OFF, "asleep: heartbeats off, SWITCH ON DISABLED in "
                       "PRE-OPERATIONAL")

    @staticmethod
    def _heartbeats_off() -> list[SdoWrite]:
        """The two heartbeat objects of a drive set to zero (CiA 301: disabled)."""
        return [SdoWrite(obj.PRODUCER_HEARTBEAT, 0, (0).to_bytes(2, "little"),
                         "producer heartbeat time: off"),
                SdoWrite(obj.CONSUMER_HEARTBEAT, 1, (0).to_bytes(4, "little"),
                         "consumer heartbeat time of the host: off")]

    def _heartbeats_on(self, axis: _Axis) -> list[SdoWrite]:
        """The setup plan's heartbeat writes for ``axis`` (0x1017, then 0x1016:1)."""
        return [w for w in setup_plan(axis.node_id, self.params)
                if w.index in (obj.PRODUCER_HEARTBEAT, obj.CONSUMER_HEARTBEAT)]

    async def _write_all(self, axis: _Axis, writes: list[SdoWrite]) -> None:
        for write in writes:
            await self._sdo_write(axis, write)

    def _finish_stop(self, failures: list[str]) -> None:
        self._operational = False
        self._stopping = False
        self._stop_cycle()
        for axis in self.axes:
            axis.heartbeat_watch = axis.tpdo_watch = None
            self.transport.send(COB_NMT, nmt(NMT_PRE_OPERATIONAL, axis.node_id))
        # the host heartbeat goes on until close(): this computer is still alive
        if failures:
            if self.state not in (DriveState.LOST, DriveState.FAULT):
                self.set_state(DriveState.FAULT, failures[0])
            raise DriveSequenceError("; ".join(failures))
        self.set_state(DriveState.OFF, "stopped")

    async def _step(self, step: str, controlword: int, expected: State) -> None:
        for axis in self.axes:
            axis.controlword = controlword
        await self._until(step, self.axes, lambda a: a.state is expected, expected.value)

    def _until(self, step: str, axes: Sequence[_Axis], ready: Callable[[_Axis], bool],
               expected: str, timeout: float | None = None) -> Future[None]:
        """A future that ends once every axis in ``axes`` is ``ready`` in a TPDO sampled
        after the next SYNC (the first to carry the new controlword)."""
        fut: Future[None] = Future(self.clock)
        if not axes:
            fut.set_result(None)
            return fut
        waiter = _Waiter(step, axes, ready, self._sync_count + 1, fut)
        limit = self.params.step_timeout if timeout is None else timeout

        def expire() -> None:
            if fut.done():
                return
            self._waiters.remove(waiter)
            late = [a for a in axes if not (a.sample >= waiter.min_sample and ready(a))]
            fut.set_exception(DriveSequenceError("; ".join(
                f"{a.label}: no {expected} after '{step}' within {limit:g} s, "
                f"{a.describe()}" for a in late)))

        waiter.timer = self.clock.call_later(limit, expire)
        self._waiters.append(waiter)
        return fut

    def _check_waiters(self) -> None:
        for waiter in list(self._waiters):
            if all(a.sample >= waiter.min_sample and waiter.ready(a) for a in waiter.axes):
                self._waiters.remove(waiter)
                if waiter.timer is not None:
                    waiter.timer.cancel()
                waiter.future.set_result(None)

    def _fail_waiters(self, err: Exception) -> None:
        waiters, self._waiters = self._waiters, []
        for waiter in waiters:
            if waiter.timer is not None:
                waiter.timer.cancel()
            if not waiter.future.done():
                waiter.future.set_exception(err)

    async def _sdo_write(self, axis: _Axis, write: SdoWrite) -> None:
        try:
            await self.transport.sdo_download(axis.node_id, write.index, write.subindex,
                                              write.data)
        except SdoError as exc:
            raise DriveSequenceError(f"{axis.label}: setup of {write.what} failed: {exc}") from None

    async def _sdo_read(self, axis: _Axis, index: int, what: str) -> bytes:
        try:
            return await self.transport.sdo_upload(axis.node_id, index, 0)
        except SdoError as exc:
            raise DriveSequenceError(f"{axis.label}: reading {what} failed: {exc}") from None

    # -- cyclic path ----------------------------------------------------------
    def _tick(self) -> None:
        now = self.clock.now()
        self._supervise(now)
        send = self.transport.send
        pack = PDO1.pack
        for axis in self.axes:
            send(COB_RPDO1 + axis.node_id, pack(axis.controlword, axis.target))
        send(COB_SYNC, b"")
        self._sync_count += 1
        self._sync_time = now

    def _send_heartbeat(self) -> None:
        self.transport.send(COB_HEARTBEAT + self.params.host_node, heartbeat(STATE_OPERATIONAL))

    def _stop_cycle(self) -> None:
        self._supervised_at = None
        if self._cycle_timer is not None:
            self._cycle_timer.cancel()
            self._cycle_timer = None

    def _stop_heartbeat(self) -> None:
        if self._heartbeat_timer is not None:
            self._heartbeat_timer.cancel()
            self._heartbeat_timer = None

    def _supervise(self, now: float) -> None:
        if self.state is DriveState.LOST:
            return
        p = self.params
        if self._supervised_at is not None:
            # a cycle that came late: the host did not run (nor send a SYNC) meanwhile
            self.host_late += max(0.0, now - self._supervised_at - p.cycle)
        self._supervised_at = now
        late = self.host_late
        for axis in self.axes:
            if axis.heartbeat_watch is not None:
                silent = now - max(axis.last_heartbeat, axis.heartbeat_watch) \
                    - (late - axis.late_at_heartbeat)
                if silent > p.heartbeat_timeout:
                    self._lose(axis, "heartbeat", f"no heartbeat for {silent:.3f} s")
                    return
            if axis.tpdo_watch is not None:
                silent = now - max(axis.last_tpdo, axis.tpdo_watch) - (late - axis.late_at_tpdo)
                if silent > p.tpdo_timeout_cycles * p.cycle:
                    self._lose(axis, "tpdo", f"no TPDO for {silent:.3f} s")
                    return

    def _on_tpdo(self, axis: _Axis, data: bytes, t: float) -> None:
        if len(data) != PDO1.size:
            self.count("bad_tpdo")
            return
        axis.statusword, axis.velocity = PDO1.unpack(data)
        axis.sample = self._sync_count
        axis.last_tpdo = t
        axis.late_at_tpdo = self.host_late
        left, right = self.axes
        if left.sample == right.sample == self._sync_count and self._delivered != self._sync_count:
            self._delivered = self._sync_count
            from_wire = self.units.from_wire
            self.deliver(WheelSpeeds(self._sync_time, from_wire(left.velocity),
                                     from_wire(right.velocity)))
        if axis.statusword & 0x6F != 0x27 and self.state is DriveState.ENABLED \
                and not self._stopping:   # left OPERATION ENABLED (x01x 0111)
            self._trip(axis, f"left OPERATION ENABLED: {axis.describe()}")
        if self._waiters:
            self._check_waiters()

    def _on_heartbeat(self, axis: _Axis, data: bytes, t: float) -> None:
        if len(data) != 1:
            self.count("bad_heartbeat")
            return
        state = data[0] & 0x7F
        axis.last_heartbeat = t
        axis.late_at_heartbeat = self.host_late
        axis.nmt_state = state
        if self._operational and state != STATE_OPERATIONAL:
            what = "rebooted (boot-up)" if state == STATE_BOOTUP else (
                f"reports NMT state {NMT_STATES.get(state, hex(state))}")
            self._lose(axis, "nmt_state", what)

    def _on_emcy(self, axis: _Axis, data: bytes, _t: float) -> None:
        if len(data) != 8:
            self.count("bad_emcy")
            return
        code, register = decode_emcy(data)
        axis.error_code = code
        self.count("emcy")
        self.publish("drive_emcy", side=axis.side, node=axis.node_id, code=code,
                     register=register)

    # -- losing and tripping --------------------------------------------------
    def _safe_targets(self) -> None:
        for axis in self.axes:
            axis.target = 0
            axis.controlword = CW_QUICK_STOP

    def _lose(self, axis: _Axis, cause: str, what: str) -> None:
        if self.state is DriveState.LOST:
            return
        reason = f"{axis.label}: {what}"
        self._safe_targets()
        self._operational = False
        self.publish("drive_lost", side=axis.side, node=axis.node_id, cause=cause, reason=reason)
        self.set_state(DriveState.LOST, reason)
        self._fail_waiters(DriveSequenceError(reason))

    def _trip(self, axis: _Axis, what: str) -> None:
        reason = f"{axis.label}: {what}"
        self._safe_targets()
        self.publish("drive_fault", side=axis.side, node=axis.node_id,
                     statusword=axis.statusword, error_code=axis.error_code, reason=reason)
        self.set_state(DriveState.FAULT, reason)
