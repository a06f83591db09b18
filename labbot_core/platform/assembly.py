"""Build the platform from the configuration: real drivers on real or simulated devices.

Each seam's ``impl`` key says whether it talks to hardware or to the simulated
lab. The drivers are the same either way: only their byte transport changes
(a CAN interface or the emulated CAN side; a serial port, an emulator's pty in
real time, or a direct link to the emulator in accelerated runs).

Power save on the charger (:meth:`Platform.sleep`, :meth:`Platform.wake`,
:attr:`Platform.wake_time`), the way a real robot saves power and wear
while it waits between runs, through the devices' own protocols: motion must
be idle and is then refused; the drives are stopped and every heartbeat and
the SYNC switched off (CiA 301); each LMS-200 stops continuous output; the
gyro is NMT-stopped; localization is paused with its estimate kept; the
simulated ground truth stops ticking. The CAN bus and the serial lines are
silent then and (simulated) nothing is left on the clock, so idle hours cost
no events. Wake-up reverses it and ends once localization has settled on
the reflectors again (or its time is up: the status then says why motion
would be refused). ``platform_sleep`` and ``platform_wake`` are published.
"""

from __future__ import annotations

import math

from labbot_core.config import Config
from labbot_core.errors import ConfigError, LabBotError, Problem
from labbot_core.events import EventBus
from labbot_core.geometry import Pose2D
from labbot_core.hw.can_gyro import CanGyro
from labbot_core.hw.cantransport import CanTransport, open_can_transport
from labbot_core.hw.cia402.driver import Cia402Drive
from labbot_core.hw.lms200.driver import Lms200, Lms200Options
from labbot_core.hw.lms200.transport import SerialTransport, Transport
from labbot_core.localization.localizer import LocalizationStatus, Localizer, LocalizerSettings
from labbot_core.localization.settings import EkfParams
from labbot_core.motion.controller import MotionController
from labbot_core.motion.field import MapDistance
from labbot_core.motion.settings import MotionParams
from labbot_core.planning.labmap import LabMap
from labbot_core.planning.planner import Planner
from labbot_core.sim.lab import LASER_SECTIONS, SimLab, mount_of
from labbot_core.timing import Scheduler

__all__ = ["Platform", "PlatformSleepError", "build_platform"]

#: how often the sleep and the wake look at what they wait for (clock seconds)
_POLL = 0.02
#: the wheels count as at rest for the sleep below this (rad/s): over a day's sleep,
#: integrated as one step, that is well under a micrometre
_AT_REST = 1e-9
#: how long the wake waits for localization to settle before it reports it unsettled
_SETTLE_LIMIT = 5.0


class PlatformSleepError(LabBotError):
    """The platform could not go to sleep or wake up: the message names the part and why."""


class Platform:
    """Drive, gyro, lasers, localization and motion of one robot."""

    def __init__(self, config: Config, clock: Scheduler, events: EventBus, lab_map: LabMap,
                 can: CanTransport, lasers: dict[str, Transport], start: Pose2D,
                 planner: Planner | None = None, sim: SimLab | None = None) -> None:
        self.config = config
        self.clock = clock
        self.events = events
        self.map = lab_map
        self.sim = sim
        self.can = can
        self.drive = Cia402Drive.from_config(clock, can, config, events)
        self.gyro = CanGyro.from_config(clock, can, config, events)
        self.lasers = []
        for name, transport in lasers.items():
            section = LASER_SECTIONS[name]
            opts = Lms200Options.from_config(config, section)
            self.lasers.append(Lms200(name, clock, mount_of(config, section), transport,
                                      resolution_deg=opts.resolution_deg, baud=opts.baud,
                                      power_on_baud=opts.power_on_baud,
                                      measuring_mode=opts.measuring_mode,
                                      request_timeout=opts.request_timeout, events=events))
        self.localizer = Localizer(clock, lab_map, EkfParams.from_config(config),
                                   LocalizerSettings.from_config(config), self.lasers, start,
                                   events)
        self.drive.add_listener(self.localizer.on_wheels)
        self.gyro.add_listener(self.localizer.on_gyro)
        for laser in self.lasers:
            laser.add_listener(self.localizer.on_scan)
        self.planner = planner or Planner.for_map(lab_map)
        self.motion = MotionController(
            clock, self.drive, self.localizer, self.planner, lab_map, self.lasers,
            MotionParams.from_config(config, lab_map.robot_radius), events,
            MapDistance(lab_map, post_diameter=config["localization.reflector_diameter"]))
        self._asleep = False
        self._sleeping = False     # a sleep or a wake is in progress
        #: how long the latest wake took (clock seconds), None before the first
        self.last_wake: float | None = None
        self.slept_at: float | None = None

    # -- power save ------------------------------------------------------------
    @property
    def asleep(self) -> bool:
        """True from the start of :meth:`sleep` to the end of :meth:`wake`."""
        return self._asleep

    @property
    def wake_time(self) -> float:
        """Clock seconds a wake-up takes: the latest one measured (with a 20 % margin), or
        before the first an estimate from the configuration: drive enable (the heartbeat
        SDOs and four 402 steps of a SYNC cycle each, with their state delays), the lasers'
        mode switch and first scans, and localization's lag and status check."""
        if self.last_wake is not None:
            return 1.2 * self.last_wake + 0.05
        d = self.drive.params
        drive = 8 * d.cycle + 0.05
        lasers = max((2 * sc.period + 0.01 for sc in self.lasers), default=0.0)
        loc = self.localizer.settings.lag + 0.1 + 2 * _POLL
        return drive + lasers + loc + 0.1

    async def sleep(self) -> None:
        """Put every part to its power-save state (see the module docstring).

        Refused (:class:`~labbot_core.motion.controller.SleepRefused`) unless motion
        is idle; a part that fails to go to sleep wakes the others up again and the
        error is raised as :class:`PlatformSleepError`.
        """
        if self._asleep or self._sleeping:
            raise PlatformSleepError("the platform is already asleep")
        self.motion.enter_sleep()
        self._asleep = self._sleeping = True
        t0 = self.clock.now()
        try:
            # localization first: it keeps the estimate of the platform standing here,
            # and no sensor falling silent on purpose can degrade it
            self.localizer.pause()
            for laser in self.lasers:
                await laser.pause()
            self.gyro.sleep()
            await self.drive.sleep()   # its SDO answers also see the gyro's NMT stop delivered
            if self.sim is not None:
                truth = self.sim.truth
                end = self.clock.now() + 30.0
                while not truth.at_rest(_AT_REST) and self.clock.now() < end:
                    await self.clock.sleep(_POLL)
                truth.pause()
        except LabBotError as exc:
            self._sleeping = False
            self.events.publish("platform_sleep_failed", reason=str(exc))
            try:
                await self._wake_parts()
            finally:
                self._asleep = False
                self.motion.leave_sleep()
            raise PlatformSleepError(f"the platform could not go to sleep: {exc}") from exc
        self._sleeping = False
        self.slept_at = self.clock.now()
        pose = self.localizer.estimate().pose
        self.events.publish("platform_sleep", took=self.slept_at - t0, x=float(pose.x),
                            y=float(pose.y), phi=float(pose.phi), wake_time=self.wake_time)

    async def wake(self) -> None:
        """Back from :meth:`sleep`: every part up, then localization settled on the reflectors.

        A drive or laser that does not come up raises (its own error, naming it);
        localization that does not settle within a few seconds is reported in the
        ``platform_wake`` event and its status (motion then refuses).
        """
        if not self._asleep:
            return
        if self._sleeping:
            raise PlatformSleepError("the platform is still going to sleep")
        self._sleeping = True
        t0 = self.clock.now()
        try:
            await self._wake_parts()
            settled = await self._settle(t0)
        finally:
            self._sleeping = False
        self._asleep = False
        self.motion.leave_sleep()
        self.last_wake = self.clock.now() - t0
        loc = self.localizer
        self.events.publish("platform_wake", took=self.last_wake, settled=settled,
                            slept=t0 - (self.slept_at if self.slept_at is not None else t0),
                            localization=loc.status.value, reason=loc.status_reason)

    async def _wake_parts(self) -> None:
        if self.sim is not None:
            self.sim.truth.resume()
        await self.drive.wake()
        await self.gyro.wake()
        for laser in self.lasers:
            if laser.state == "standby":
                await laser.resume()
        self.localizer.resume()

    async def _settle(self, t0: float) -> bool:
        """Wait until every laser has scanned, a reflector matched and the status is OK."""
        loc = self.localizer
        matched = loc.counts["matched"]
        end = self.clock.now() + _SETTLE_LIMIT
        while self.clock.now() < end:
            await self.clock.sleep(_POLL)
            fresh = all(sc.last_time is not None and sc.last_time > t0 for sc in self.lasers)
            if fresh and loc.counts["matched"] > matched and \
                    loc.status is LocalizationStatus.OK and not math.isnan(loc.pose.x):
                return True
        return False

    async def start(self) -> None:
        """Bring every device up (drives enabled, gyro and lasers streaming)."""
        await self.drive.start()
        await self.gyro.start()
        for laser in self.lasers:
            await laser.start()
        self.localizer.start()

    async def stop(self) -> None:
        """Zero the drives and bring everything to a safe state."""
        self.motion.abort("platform stopping")
        self.localizer.stop()
        await self.drive.stop()
        self.gyro.stop()
        for laser in self.lasers:
            laser.stop()

    def close(self) -> None:
        self.drive.close()
        for laser in self.lasers:
            laser.stop()
        self.can.close()
        if self.sim is not None:
            self.sim.close()


def build_platform(config: Config, clock: Scheduler, events: EventBus, lab_map: LabMap, *,
                   start: Pose2D | None = None, sim: SimLab | None = None,
                   planner: Planner | None = None) -> Platform:
    """The platform the configuration describes; simulated seams use ``sim`` (made if needed)."""
    drive_sim = config["drive.impl"] == "sim"
    gyro_sim = config["gyro.impl"] == "sim"
    if drive_sim != gyro_sim:
        raise ConfigError([Problem(str(config.file or "<defaults>"), None,
                                   "drive.impl and gyro.impl share the CAN bus: both must be "
                                   "\"sim\" or both real")])
    needs_sim = drive_sim or any(config[f"{s}.impl"] == "sim" for s in LASER_SECTIONS.values())
    if start is None:
        ch = next((s for s in lab_map.stations if s.device == "charger"), None)
        start = Pose2D(ch.x, ch.y, ch.heading) if ch is not None else Pose2D()
    if needs_sim and sim is None:
        sim = SimLab(config, clock, lab_map, start)
    can = sim.can.host if drive_sim and sim is not None else open_can_transport(config, clock)
    lasers: dict[str, Transport] = {}
    for name, section in LASER_SECTIONS.items():
        if config[f"{section}.impl"] == "sim" and sim is not None:
            if clock.realtime:
                lasers[name] = SerialTransport(sim.laser_port(name), clock)
            else:
                lasers[name] = sim.laser_transport(name)
        else:
            lasers[name] = SerialTransport(config[f"{section}.port"], clock)
    return Platform(config, clock, events, lab_map, can, lasers, start, planner, sim)
