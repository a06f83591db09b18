"""The robot as one object: the paper's server that the process control system calls.

:class:`Robot` owns the clock and everything on it: the platform (drivers,
localization, motion), the arm and its tools, the sequence scripts and their
interpreter, the attribute state machine, the inventory, and the durable
record. It runs high-level functions and the whole sample sequence as *jobs*,
one at a time, each recorded in the store (begin, commands, end with the
attributes, consumables and samples in one transaction) before it is
reported done.

Threads: in real time the scheduler runs on a thread of its own
(:meth:`start`) and every public method may be called from any thread; the
call is carried out on the scheduler's thread and waited for. Accelerated
(tests, benchmarks, the soak), the caller drives the clock
(:meth:`run_until_complete`) and calls the methods from that same thread, or
:meth:`start_in_thread` drives it on a thread of its own (a front end such as
the console on another thread; a starved thread slows the simulated lab down
but never trips a timeout), and the methods are carried out there as in real
time.

After a crash the record shows the function that began and never ended: it
is marked interrupted, its attributes are unknown, and no function that
requires them runs until an operator confirms the physical state
(:meth:`confirm_state`). Interrupted work is never restarted by itself.
"""

from __future__ import annotations

import concurrent.futures
import dataclasses
import itertools
import logging
import tempfile
import threading
import time
from collections.abc import Callable, Iterable, Mapping
from pathlib import Path
from typing import Any, TypeVar

from labbot_core.api.dryrun import DryRunReport, dry_run
from labbot_core.api.types import FunctionInfo, JobInfo, JobState, UnmetInfo
from labbot_core.config import Config
from labbot_core.errors import InputError, LabBotError
from labbot_core.events import EventBus, Subscription
from labbot_core.lab import Inventory, OutOfStock
from labbot_core.planning import load_map
from labbot_core.platform import build_platform
from labbot_core.platform.ops import MotionPlatformOps
from labbot_core.script.interpreter import Interpreter, ScriptBusy
from labbot_core.script.sequence import SequenceStep, load_sequence
from labbot_core.sim.faults import FaultInjector
from labbot_core.sim.operations import build_workcell
from labbot_core.statemachine import StateMachine, StateRefused, load_tables
from labbot_core.statemachine.settings import relaxed_from_config
from labbot_core.store import (
    DuplicateRequest,
    Result,
    Sample,
    SqliteStateStore,
    Store,
    scripts_hash,
)
from labbot_core.timing import Future, Scheduler, Task
from labbot_core.timing.heap import freeze_heap, thaw_heap

__all__ = ["FunctionRefused", "RequestReused", "Robot", "RobotBusy", "UnknownJob"]

T = TypeVar("T")


log = logging.getLogger(__name__)


class RobotBusy(LabBotError):
    """A job is running; the robot does one thing at a time."""


class UnknownJob(LabBotError):
    """No job of that id (in this run of the robot)."""

    def __init__(self, job_id: str) -> None:
        self.job_id = job_id
        super().__init__(f"no job {job_id!r}")


class RequestReused(LabBotError):
    """A request id the record already gave to a job of an earlier run of the robot.

    Within one run a retried request id returns its job; after a restart the job is
    only in the record (``job``), so the request is refused rather than run twice.
    """

    def __init__(self, request_id: str, job: str) -> None:
        self.request_id = request_id
        self.job = job
        super().__init__(f"request {request_id!r} belongs to job {job} (see labbot audit "
                         f"--job {job}); it is not run again")


class FunctionRefused(LabBotError):
    """A function may not run now: the unmet attributes, or another reason."""

    def __init__(self, function: str, message: str, unmet: tuple[UnmetInfo, ...] = ()) -> None:
        self.function = function
        self.unmet = unmet
        super().__init__(message)


def _unmet_info(exc: StateRefused) -> tuple[UnmetInfo, ...]:
    return tuple(UnmetInfo(u.attribute, u.required, u.current) for u in exc.unmet)


class Robot:
    """The whole robot on one clock (see the module docstring)."""

    def __init__(self, config: Config, *, realtime: bool | None = None,
                 store_path: str | Path | None = None) -> None:
        self.config = config
        if realtime is None:
            realtime = config["sim.clock"] == "realtime"
        self.clock = Scheduler(realtime=realtime, speed=config["sim.speed"])
        self.events = EventBus(self.clock)
        self.map = load_map(config["robot.map"])
        self.scripts = Path(config["script.dir"])
        self.platform = build_platform(config, self.clock, self.events, self.map)
        truth = self.platform.sim.truth.pose if self.platform.sim is not None else None
        self.platform_ops = MotionPlatformOps(self.platform.motion, self.map, at="charger",
                                              truth=truth)
        self.inventory = Inventory.from_config(config, self.events)
        if self.platform.sim is None:
            raise LabBotError("only the simulated lab is supported so far: the arm, the "
                              "gripper and the camera have no real drivers yet (use --sim)")
        self.parts = build_workcell(self.clock, config, self.events, self.platform_ops,
                                    self.inventory)
        #: the simulated lab's faults, for tests and the soak
        self.faults = FaultInjector(self.clock, self.platform.sim, self.parts, self.events)
        self.run_name = config["robot.run"]
        if store_path is None:
            self._tmp = tempfile.TemporaryDirectory(prefix="labbot-")
            store_path = Path(self._tmp.name) / "labbot.db"
        self.store = Store.open(store_path, clock=self.clock)
        tables = load_tables(self.scripts)
        self.machine = StateMachine(tables, relaxed=relaxed_from_config(config, tables),
                                    store=SqliteStateStore(self.store), events=self.events,
                                    clock=self.clock)
        self.interpreter = Interpreter(self.clock, self.parts.ops, root=self.scripts,
                                       events=self.events, machine=self.machine,
                                       max_depth=config["script.max_depth"])
        self.jobs: dict[str, JobInfo] = {}
        self._by_request: dict[tuple[str, str], str] = {}
        self._job_ids = itertools.count(1)
        self._current: JobInfo | None = None
        self._task: Task[None] | None = None
        self._thread: threading.Thread | None = None
        self._stop_driving: threading.Event | None = None
        self._halted: BaseException | None = None
        self.started = False
        self._frozen = False
        self._recover()

    # -- threads --------------------------------------------------------------
    def _on_loop(self) -> bool:
        return self._thread is None or threading.current_thread() is self._thread

    def _call(self, fn: Callable[..., T], *args: Any) -> T:
        """Run ``fn(*args)`` on the scheduler's thread and return its result."""
        if self._on_loop():
            return fn(*args)
        if self._halted is not None:
            raise LabBotError(f"the robot's clock stopped: {type(self._halted).__name__}: "
                              f"{self._halted}")
        done: concurrent.futures.Future[T] = concurrent.futures.Future()

        def run() -> None:
            try:
                done.set_result(fn(*args))
            except BaseException as exc:  # handed to the calling thread
                done.set_exception(exc)

        self.clock.call_soon(run)
        return done.result(timeout=30.0)

    # -- life cycle -----------------------------------------------------------
    def start(self, timeout: float = 60.0) -> None:
        """Bring the platform up; in real time, start the scheduler's thread first."""
        if self.clock.realtime and self._thread is None:
            self._frozen = True      # no full-heap collection in the middle of a move
            freeze_heap()
            self._thread = self.clock.start_thread("labbot-robot")
            fut: concurrent.futures.Future[None] = concurrent.futures.Future()

            def go() -> None:
                task = self.clock.spawn(self.platform.start(), name="platform start")
                task.add_done_callback(lambda t: fut.set_exception(t.exception())
                                       if t.exception() else fut.set_result(None))

            self.clock.call_soon(go)
            fut.result(timeout=timeout)
        else:
            self.clock.run_until_complete(self.clock.spawn(self.platform.start()),
                                          timeout=timeout)
        self.started = True
        self.events.publish("robot_started", name=self.config["robot.name"],
                            simulated=self.config.simulated)

    def start_in_thread(self, *, pace: float | None = None, timeout: float = 60.0) -> None:
        """Accelerated: bring the platform up, then drive the clock on a thread of its own.

        ``pace`` caps the clock at that many times the wall clock (None: as
        fast as it runs). From then on every public method may be called from
        any thread, as in real time; :meth:`close` stops the thread.
        """
        if self.clock.realtime:
            raise LabBotError("start_in_thread drives an accelerated clock; a real-time "
                              "robot runs its own thread (start)")
        if pace is not None and not pace > 0:
            raise LabBotError(f"pace must be positive, got {pace}")
        self.start(timeout)
        stop = self._stop_driving = threading.Event()
        clock = self.clock

        def drive() -> None:
            wall0, t0 = time.monotonic(), clock.now()
            try:
                while not stop.is_set():
                    clock.run_until(clock.now() + 0.01)
                    if pace is not None:
                        ahead = (clock.now() - t0) / pace - (time.monotonic() - wall0)
                        if ahead > 0:
                            stop.wait(ahead)
            except Exception as exc:  # reported by an event and to every later call
                self._halted = exc
                self.events.publish("robot_halted", reason=f"{type(exc).__name__}: {exc}")

        self._thread = threading.Thread(target=drive, name="labbot-robot", daemon=True)
        self._thread.start()

    def close(self) -> None:
        """Stop the clock's thread and release the devices and the record.

        A job still running is aborted first (a controlled stop, recorded as
        such), so that closing never leaves a function half-written.
        """
        if self._current is not None:
            self._abort_for_shutdown()
        if self._stop_driving is not None:
            self._stop_driving.set()
        if self._thread is not None:
            self.clock.stop()
            self._thread.join(5.0)
            self._thread = None
        self.platform.close()
        self.parts.vision.camera.close()
        self.parts.arm.close()
        self.store.close()
        if self._frozen:
            self._frozen = False
            thaw_heap()
        if getattr(self, "_tmp", None) is not None:
            self._tmp.cleanup()

    def _abort_for_shutdown(self) -> None:
        try:
            self.abort("shutdown")
        except LabBotError:
            log.exception("abort at shutdown")
            return
        if self._thread is None:  # accelerated: let the controlled stop run its course
            end = self.clock.now() + 30.0
            while self._current is not None and self.clock.now() < end:
                self.clock.run_for(0.1)
        else:
            deadline = time.monotonic() + 10.0
            while self._current is not None and time.monotonic() < deadline:
                time.sleep(0.05)

    def idle_until(self, t: float) -> None:
        """Accelerated: wait on the charger until clock time ``t``, nothing requested.

        A platform that can sleep (sensors and drives in their power-save
        states) sleeps through the wait and wakes up before ``t``, so the idle
        time is skipped rather than simulated scan by scan.
        """
        if self._thread is not None:
            raise LabBotError("idle_until drives an accelerated clock")
        if self._current is not None:
            raise RobotBusy(f"busy with {self._current.name}")
        if t <= self.clock.now():
            return
        sleep = getattr(self.platform, "sleep", None)
        if sleep is None or self.platform_ops.at != "charger":
            self.clock.run_until(t)
            return
        wake_time = self.platform.wake_time
        if t - self.clock.now() <= 2 * wake_time:
            self.clock.run_until(t)
            return
        self.clock.run_until_complete(self.clock.spawn(sleep()), timeout=60.0)
        self.clock.run_until(max(self.clock.now(), t - wake_time))
        self.clock.run_until_complete(self.clock.spawn(self.platform.wake()), timeout=120.0)
        self.clock.run_until(t)

    @property
    def alive(self) -> bool:
        """False once the real-time scheduler's thread has died (a call on it raised)."""
        return self._thread is None or self._thread.is_alive()

    def run_until_complete(self, fut: Future[T], timeout: float | None = None) -> T:
        """Accelerated: drive the clock until ``fut`` is done."""
        return self.clock.run_until_complete(fut, timeout)

    def _recover(self) -> None:
        """Mark what a crash interrupted; the machine restored its attributes from the record."""
        for entry in self.store.interrupted():
            self.store.mark_interrupted(entry.id, "the robot stopped during the function; "
                                        "its attributes are unknown until confirmed",
                                        self.machine.state)
            self.events.publish("interrupted", function=entry.function, job=entry.job,
                                unknown=self.machine.unknown())

    # -- functions --------------------------------------------------------------
    def function_names(self) -> list[str]:
        return sorted(self.machine.tables.functions)

    def functions(self) -> list[FunctionInfo]:
        """Every high-level function, whether it may run now, and if not why."""
        return self._call(self._functions)

    def _functions(self) -> list[FunctionInfo]:
        out = []
        present = {p.stem for p in self.scripts.rglob("*.seq")}
        for name in self.function_names():
            unmet = tuple(UnmetInfo(u.attribute, u.required, u.current)
                          for u in self.machine.unmet(name))
            reason = ""
            if name not in present:
                reason = f"no script {name}.seq yet"
            else:
                try:
                    self.inventory.check(name)
                except OutOfStock as exc:
                    reason = str(exc)
            out.append(FunctionInfo(name, not unmet and not reason, unmet, reason,
                                    name in present))
        return out

    # -- jobs -------------------------------------------------------------------
    def call(self, function: str, *, who: str = "operator",
             request_id: str | None = None) -> JobInfo:
        """Start the high-level function ``function``; a refusal raises before anything moves."""
        return self._call(self._submit, "function", function, who, request_id)

    def sequence(self, *, who: str = "operator", request_id: str | None = None) -> JobInfo:
        """Start the whole sample sequence of ``scripts/sequence.txt``."""
        return self._call(self._submit, "sequence", "sequence", who, request_id)

    def job(self, job_id: str) -> JobInfo:
        job = self.jobs.get(job_id)
        if job is None:
            raise UnknownJob(job_id)
        return job

    def _submit(self, kind: str, name: str, who: str, request_id: str | None) -> JobInfo:
        if request_id is not None:
            known = self._by_request.get((who, request_id)) or \
                self.store.job_for_request(who, request_id)
            if known is not None and known in self.jobs:
                return self.jobs[known]
            if known is not None:
                raise RequestReused(request_id, known)
        if self._current is not None:
            raise RobotBusy(f"busy with {self._current.kind} {self._current.name} "
                            f"(job {self._current.id})")
        if getattr(self.platform, "asleep", False):
            raise FunctionRefused(name, f"{kind} {name}: the platform is asleep on the charger "
                                  "(power save); it wakes up before the next request "
                                  "(idle_until) and cannot run anything meanwhile")
        if kind == "sequence":
            steps = load_sequence(self.scripts)
            self.inventory.check_sequence([s.name for s in steps if s.kind == "function"])
        else:
            steps = [SequenceStep("function", name)]
            self._precheck(name)
        job = JobInfo(f"job-{self.clock.timestamp():.0f}-{next(self._job_ids)}", kind, name,
                      who, request_id, steps=len(steps), created=self.clock.now())
        try:
            self.store.register_job(job.id, who, request_id)
        except DuplicateRequest as exc:
            raise RequestReused(str(request_id), exc.job) from None
        self.jobs[job.id] = job
        if request_id is not None:
            self._by_request[(who, request_id)] = job.id
        self._current = job
        self._task = self.clock.spawn(self._run_job(job, steps), name=f"job {job.id}")
        self.events.publish("job", id=job.id, state=job.state.value, kind=kind, name=name,
                            who=who)
        return job

    def _precheck(self, function: str) -> None:
        if function not in self.machine.tables.functions:
            raise FunctionRefused(function, f"unknown function {function!r}")
        unmet = self.machine.unmet(function)
        if unmet:
            exc = StateRefused(function, unmet)
            raise FunctionRefused(function, str(exc), _unmet_info(exc))
        self.inventory.check(function)

    async def _run_job(self, job: JobInfo, steps: list[SequenceStep]) -> None:
        job.state = JobState.RUNNING
        job.started = self.clock.now()
        self.events.publish("job", id=job.id, state=job.state.value, steps=job.steps)
        try:
            for k, step in enumerate(steps):
                job.current = str(step)
                self.events.publish("job_progress", id=job.id, step=k, steps=job.steps,
                                    current=job.current)
                if step.kind == "wait":
                    await self._wait(step)
                else:
                    job.results.append(await self._run_function(job, step.name))
                job.step = k + 1
            job.state = JobState.DONE
        except FunctionRefused as exc:
            job.state = JobState.REFUSED
            job.error = str(exc)
            job.unmet = exc.unmet
        except _Aborted as exc:
            job.state = JobState.ABORTED
            job.error = str(exc)
        except LabBotError as exc:
            job.state = JobState.FAILED
            job.error = str(exc)
        except Exception as exc:  # a bug outside a function: the job still ends, and says so
            log.exception("job %s failed on an internal error", job.id)
            job.state = JobState.FAILED
            job.error = f"internal error: {type(exc).__name__}: {exc}"
        finally:
            job.ended = self.clock.now()
            job.current = ""
            self._current = None
            self.events.publish("job", id=job.id, state=job.state.value, error=job.error,
                                step=job.step, steps=job.steps)

    async def _wait(self, step: SequenceStep) -> None:
        """Wait for a device: ask the simulated one; else the step's seconds."""
        devices = self.parts.devices
        ready = {"sampler": lambda: devices.sampler.wait(),
                 "centrifuge": lambda: devices.centrifuge.wait_stopped(),
                 "cedex": lambda: devices.cedex.wait_idle()}.get(step.name)
        if ready is not None:
            await ready()
        elif step.seconds:
            await self.clock.sleep(step.seconds)
        else:
            raise LabBotError(f"{step}: no way to wait for the {step.name} (give seconds)")

    async def _run_function(self, job: JobInfo, function: str) -> dict[str, Any]:
        before = dict(self.machine.state)
        t0 = self.clock.now()
        try:
            self.inventory.begin(function)
        except OutOfStock as exc:
            raise FunctionRefused(function, str(exc)) from None
        unmet = self.machine.unmet(function) if function in self.machine.tables.functions \
            else []
        if unmet:  # refused: recorded as such, nothing begins
            self.inventory.cancel(function)
            exc = StateRefused(function, unmet)
            self.store.refuse_function(job.id, function, job.who, scripts_hash(self.scripts),
                                       self.machine.state, Result.refused(exc.unmet, str(exc)))
            raise FunctionRefused(function, str(exc), _unmet_info(exc))
        # nothing moves without the record of its start (a full disk stops it here)
        try:
            entry = self.store.begin_function(job.id, function, job.who,
                                              scripts_hash(self.scripts), before)
        except LabBotError:
            self.inventory.cancel(function)
            raise
        try:
            task = self.interpreter.invoke(function)
        except LabBotError as exc:  # a broken script, a busy interpreter: it never started
            self.inventory.cancel(function)
            self.store.commit_function(entry, Result.failed(f"not started: {exc}"),
                                       self.machine.state, consumables=self.inventory.stock())
            if isinstance(exc, StateRefused):
                raise FunctionRefused(function, str(exc), _unmet_info(exc)) from None
            if isinstance(exc, InputError):  # a broken edit: refused before anything moved
                raise FunctionRefused(function, str(exc)) from None
            if isinstance(exc, ScriptBusy):
                raise RobotBusy(str(exc)) from None
            raise
        n_margins = len(self.parts.arm.margin_log)
        n_errors = len(self.parts.workcell.tool_errors)
        try:
            await task
        except Exception as exc:
            if not isinstance(exc, LabBotError):  # a bug: recorded, and the job fails with it
                log.exception("%s failed on an internal error", function)
                exc = LabBotError(f"internal error in {function}: "
                                  f"{type(exc).__name__}: {exc}")
            self.inventory.fail(function)
            self.store.commit_function(entry, Result.failed(str(exc)), self.machine.state,
                                       consumables=self.inventory.stock())
            if self.interpreter.state.value == "aborted":
                raise _Aborted(str(exc)) from None
            raise exc from None
        self.inventory.complete(function)
        samples = self._samples()
        self.store.commit_function(entry, Result.done(), self.machine.state, samples,
                                   consumables=self.inventory.stock())
        for smp in samples:
            self.events.publish("sample", barcode=smp.barcode, run=smp.run,
                                cell_density=smp.cell_density, viability=smp.viability,
                                t=smp.t)
        margins = self.parts.arm.margin_log[n_margins:]
        worst = min(margins, key=lambda m: m.path_margin) if margins else None
        errors = self.parts.workcell.tool_errors[n_errors:]
        return {"function": function, "duration_s": self.clock.now() - t0,
                "attributes": dict(self.machine.state),
                "device": self.parts.workcell.docked,
                "margin_deg": None if worst is None else worst.path_margin,
                "margin_joint": None if worst is None else worst.path_joint,
                "tool_errors_mm": [1e3 * e for _dev, e in errors]}

    def _samples(self) -> list[Sample]:
        """Barcode tubes stored since the last function, with their CEDEX figures."""
        out = []
        results = self.parts.devices.cedex.results
        for tube in self.parts.workcell.take_samples():
            barcode = getattr(tube, "barcode", None) or tube.id
            found = next((r for r in reversed(results)
                          if abs(r.sampled_at - (tube.sampled_at or -1.0)) < 1e-6), None)
            out.append(Sample(barcode, self.run_name,
                              found.reading.viable_density if found else None,
                              100.0 * found.reading.viability if found else None,
                              tube.sampled_at))
        return out

    def dry_run(self, steps: list[SequenceStep] | None = None) -> DryRunReport:
        """Check the sequence (or ``steps``) from the robot's state now; nothing moves."""
        def snapshot() -> tuple[dict[str, str], Inventory, str | None]:
            return (dict(self.machine.state), Inventory.from_dict(self.inventory.to_dict()),
                    self.platform_ops.at)

        # the state is read on the robot's thread; the check runs on the caller's
        attributes, books, at = self._call(snapshot)
        return dry_run(self.config, self.map, scripts=self.scripts, attributes=attributes,
                       inventory=books, at=at, steps=steps)

    # -- control ----------------------------------------------------------------
    def pause(self) -> None:
        self.interpreter.pause()

    def resume(self) -> None:
        self.interpreter.resume()

    def step(self) -> None:
        self.interpreter.step()

    def abort(self, who: str = "operator") -> None:
        """Stop whatever runs, in a controlled way (accepted from any operator)."""
        def go() -> None:
            self.interpreter.abort()
            self.platform.motion.abort(f"abort by {who}")
            self.store.record_action(who, "abort")
        self._call(go)

    def set_breakpoint(self, file: str, line: int) -> None:
        # on the scheduler's thread: the interpreter iterates the set before every line
        self._call(self.interpreter.add_breakpoint, file, line)

    def clear_breakpoint(self, file: str, line: int) -> None:
        self._call(self.interpreter.remove_breakpoint, file, line)

    def acknowledge(self, who: str = "operator") -> None:
        """An operator's go-ahead after an obstacle stop (refused while the field is occupied)."""
        def go() -> None:
            self.platform.motion.acknowledge(who)
            self.store.record_action(who, "acknowledged an obstacle stop")
        self._call(go)

    def confirm_state(self, values: Mapping[str, str], who: str = "operator") -> None:
        """An operator states the physical state of attributes (after a crash or an error)."""
        def go() -> None:
            for attr, value in values.items():
                self.machine.confirm(attr, value, who)
            self.store.record_action(who, "confirmed the physical state",
                                     attributes_after=self.machine.state)
        self._call(go)

    def restock(self, counts: Mapping[str, int], who: str = "operator") -> dict[str, Any]:
        """What staff refilled or emptied (counts are what is there now)."""
        def go() -> dict[str, Any]:
            changed = self.inventory.restock(**dict(counts))
            self.store.record_action(who, "restock", consumables=self.inventory.stock())
            return {k: list(v) for k, v in changed.items()}
        return self._call(go)

    # -- reading ----------------------------------------------------------------
    def status(self) -> dict[str, Any]:
        return self._call(self._status)

    def _status(self) -> dict[str, Any]:
        est = self.platform.localizer.estimate()
        sx, sy, sp = est.sigma
        loc = self.platform.localizer
        motion = self.platform.motion
        pos = self.interpreter.position
        intr = motion.last_intrusion
        return {
            "time": self.clock.now(),
            "pose": {"x": est.pose.x, "y": est.pose.y, "phi": est.pose.phi,
                     "sx": sx, "sy": sy, "sphi": sp},
            "localization": {"status": loc.status.value, "reason": loc.status_reason,
                             "reflectors": list(loc.in_use)},
            "motion": {"state": motion.state.value, "field_occupied": motion.field_occupied,
                       "intrusion": list(intr[1:]) if intr else None},
            "script": {"state": self.interpreter.state.value,
                       "file": str(pos[0]) if pos else None,
                       "line": pos[1] if pos else None},
            "attributes": dict(self.machine.state),
            "unknown": list(self.machine.unknown()),
            "job": self._current.to_dict() if self._current else None,
            "consumables": self.inventory.stock(),
            "docked_at": self.platform_ops.at,
        }

    def attributes(self) -> dict[str, str]:
        return self._call(lambda: dict(self.machine.state))

    def attribute_values(self) -> dict[str, list[str]]:
        """Each attribute and the values it may take (what an operator may confirm)."""
        return self._call(lambda: {name: list(a.values)
                                   for name, a in self.machine.tables.attributes.items()})

    def samples(self, since: float | None = None) -> list[dict[str, Any]]:
        return self._call(lambda: [dataclasses.asdict(r) for r in self.store.samples(since=since)])

    def script_source(self, name: str) -> str:
        """The text of script ``name`` (a file under the scripts directory)."""
        if not name or "\0" in name or any(c in name for c in "*?[]"):
            raise LabBotError(f"{name!r}: expected a script's name or its path under "
                              f"{self.scripts}")
        path = (self.scripts / name).resolve()
        if self.scripts.resolve() not in path.parents:
            raise LabBotError(f"{name}: not a file under {self.scripts}")
        if not path.is_file():  # a function's name: its script wherever it sits
            hits = sorted(self.scripts.rglob(f"{Path(name).stem}.seq"))
            if not hits:
                raise LabBotError(f"no script {name}")
            path = hits[0]
        try:
            return path.read_text(encoding="utf-8")
        except (OSError, UnicodeDecodeError) as exc:
            raise LabBotError(f"{path}: cannot read the script: {exc}") from None

    def map_text(self) -> str:
        return Path(self.map.file).read_text(encoding="utf-8")

    def subscribe(self, kinds: Iterable[str] | None = None) -> Subscription:
        return self.events.queue(kinds)


class _Aborted(LabBotError):
    """A job ended by an abort."""
