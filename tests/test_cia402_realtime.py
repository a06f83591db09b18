"""The CiA 402 driver and the emulated drives on a python-can virtual bus, in real time.

Two canopen networks share a virtual channel (host and emulated nodes); a raw
python-can bus on the same channel records every frame independently of our
code. canopen's own PDO reader and CiA 402 master (``BaseNode402``) serve as
oracles for the emulated drive. Each test takes well under a second of wall
time.
"""

from __future__ import annotations

import logging
import re
import struct
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import can
import canopen
import pytest
from canopen.profiles.p402 import BaseNode402

from labbot_core.config import load_config
from labbot_core.events import Event, EventBus
from labbot_core.hw.cantransport import CanopenTransport, open_network
from labbot_core.hw.cantransport.sdo import download_request, upload_request
from labbot_core.hw.cia402 import Cia402Drive, Cia402Params, State, decode_statusword, setup_plan
from labbot_core.hw.cia402.objects import drive_object_dictionary
from labbot_core.hw.drive import DriveState
from labbot_core.sim.drive_node import ERROR_RPDO_TIMEOUT, EmulatedCan, build_emulated_can
from labbot_core.timing import Future, Scheduler


@dataclass
class RT:
    sched: Scheduler
    can: EmulatedCan
    drive: Cia402Drive
    sniffer: can.BusABC
    events: list[Event] = field(default_factory=list)
    frames: list[can.Message] = field(default_factory=list)

    def drain(self) -> list[can.Message]:
        while (msg := self.sniffer.recv(0)) is not None:
            self.frames.append(msg)
        return self.frames

    def sent(self, can_id: int) -> list[can.Message]:
        return [m for m in self.drain() if m.arbitration_id == can_id]

    def start(self) -> None:
        self.sched.run_until_complete(self.drive.start(), timeout=2.0)

    def settle(self, done: Callable[[], bool], at_least: float, limit: float = 2.0) -> bool:
        """Run at least ``at_least`` s, then until ``done()`` (a loaded machine may lag)."""
        self.sched.run_for(at_least)
        end = self.sched.now() + limit
        while not done() and self.sched.now() < end:
            self.sched.run_for(0.01)
        return done()

    def in_thread(self, fn: Callable[[], Any], timeout: float = 5.0) -> Any:
        """Run blocking canopen calls on a thread while the scheduler serves the nodes."""
        fut: Future[Any] = Future(self.sched)

        def work() -> None:
            try:
                result = fn()
            except BaseException as exc:  # handed to the test
                self.sched.call_soon(fut.set_exception, exc)
            else:
                self.sched.call_soon(fut.set_result, result)

        threading.Thread(target=work, daemon=True).start()
        return self.sched.run_until_complete(fut, timeout=timeout)


@pytest.fixture
def rt():
    config = load_config()
    sched = Scheduler(realtime=True)
    bus = EventBus(sched)
    emulated = build_emulated_can(sched, config, rate_source=lambda t: 0.0, mode="realtime")
    sniffer = can.Bus(emulated.channel, interface="virtual")
    drive = Cia402Drive.from_config(sched, emulated.host, config, events=bus)
    r = RT(sched, emulated, drive, sniffer)
    bus.subscribe(r.events.append)
    yield r
    drive.close()
    emulated.close()
    sniffer.shutdown()


def test_start_velocity_round_trip_and_stop_on_the_wire(rt):
    rt.start()
    assert rt.drive.state is DriveState.ENABLED
    assert rt.can.left.state is rt.can.right.state is State.OPERATION_ENABLED
    rt.drive.command(2.0, -1.5)
    # 0.2 s ramp at 10 rad/s^2, then eight lag time constants
    rt.settle(lambda: abs(rt.can.left.actual_velocity() - 2.0) < 2e-3, 0.45)
    assert rt.can.left.actual_velocity() == pytest.approx(2.0, abs=2e-3)
    assert rt.can.right.actual_velocity() == pytest.approx(-1.5, abs=2e-3)
    measured = rt.drive.latest
    assert measured is not None
    assert measured.left == pytest.approx(2.0, abs=0.05)
    assert measured.right == pytest.approx(-1.5, abs=0.05)
    rt.sched.run_until_complete(rt.drive.stop(), timeout=2.0)
    assert rt.drive.state is DriveState.OFF
    assert rt.can.left.state is rt.can.right.state is State.SWITCH_ON_DISABLED

    frames = {(m.arbitration_id, bytes(m.data)) for m in rt.drain()}
    # RPDO 1: controlword 0x000F, target 12732 / -9549 increments/s
    assert (0x201, bytes.fromhex("0f00 bc310000")) in frames
    assert (0x202, bytes.fromhex("0f00 b3daffff")) in frames
    assert (0x080, b"") in frames                                  # SYNC
    assert {(0x000, b"\x01\x01"), (0x000, b"\x01\x02")} <= frames  # NMT start
    assert (0x77F, b"\x05") in frames                              # host heartbeat
    assert {(0x701, b"\x05"), (0x702, b"\x05")} <= frames          # drives, OPERATIONAL
    # TPDO 1: statusword, velocity actual, decoded independently
    tpdos = [struct.unpack("<Hi", m.data) for m in rt.sent(0x181)]
    assert all(len(m.data) == 6 for m in rt.sent(0x181))
    moving = [v for sw, v in tpdos if decode_statusword(sw) is State.OPERATION_ENABLED
              and abs(v - 12732) < 400]
    assert moving, "no TPDO showed the commanded velocity"


def test_setup_is_the_same_sdo_exchange_in_both_modes(rt):
    rt.start()
    params = Cia402Params.from_config(load_config())
    expected = [download_request(w.index, w.subindex, w.data) for w in setup_plan(1, params)]
    expected.append(upload_request(0x6061, 0))
    realtime = [bytes(m.data) for m in rt.sent(0x601)]     # written by canopen's SDO client
    assert realtime == expected
    # the accelerated run's own expedited client puts the very same bytes on its bus
    sched = Scheduler()
    emulated = build_emulated_can(sched, load_config(), rate_source=lambda t: 0.0,
                                  mode="accelerated")
    seen: list[bytes] = []
    emulated.bus.tap(lambda _t, cid, data: seen.append(data) if cid == 0x601 else None)
    drive = Cia402Drive.from_config(sched, emulated.host, load_config())
    sched.run_until_complete(drive.start(), timeout=2.0)
    assert seen == expected
    # and every request was answered "download done" / the mode, by canopen's SDO server
    answers = [bytes(m.data) for m in rt.sent(0x581)]
    assert answers[0] == bytes.fromhex("60 6060 00 00000000")
    assert answers[-1] == bytes.fromhex("4f 6160 00 03000000")   # mode display: 3
    drive.close()
    emulated.close()


def test_canopen_reads_back_the_pdo_mapping_the_driver_wrote(rt):
    rt.start()
    network = canopen.Network()
    network.NOTIFIER_CYCLE = 0.1
    network.connect(channel=rt.can.channel, interface="virtual")
    try:
        node = network.add_node(canopen.RemoteNode(2, drive_object_dictionary(2)))

        def read() -> None:
            node.rpdo.read()
            node.tpdo.read()

        rt.in_thread(read)
        rpdo, tpdo = node.rpdo[1], node.tpdo[1]
        assert (rpdo.cob_id, rpdo.enabled, rpdo.trans_type, rpdo.event_timer) == (
            0x202, True, 1, None)      # canopen reads the event timer only for types >= 254
        assert [(v.index, v.subindex, v.length) for v in rpdo.map] == [(0x6040, 0, 16),
                                                                      (0x60FF, 0, 32)]
        assert (tpdo.cob_id, tpdo.enabled, tpdo.trans_type) == (0x182, True, 1)
        assert [(v.index, v.length) for v in tpdo.map] == [(0x6041, 16), (0x606C, 32)]
        # canopen decodes the next TPDO with that mapping: the statusword says enabled
        ts = rt.in_thread(lambda: tpdo.wait_for_reception(timeout=1.0))
        assert ts is not None
        assert decode_statusword(tpdo["Statusword"].raw) is State.OPERATION_ENABLED
    finally:
        network.disconnect()


def test_canopens_402_master_drives_the_emulated_drive_by_sdo(rt, caplog):
    # no Cia402Drive here: canopen's BaseNode402 is the master, an independent oracle
    caplog.set_level(logging.ERROR, logger="canopen")   # its "fallback to SDO" notes
    network = canopen.Network()
    network.NOTIFIER_CYCLE = 0.1
    network.connect(channel=rt.can.channel, interface="virtual")
    try:
        node = network.add_node(BaseNode402(1, drive_object_dictionary(1)))

        def bring_up() -> list[str]:
            node.setup_402_state_machine(read_pdos=False)
            node.op_mode = "PROFILED VELOCITY"
            seen = [node.state]
            node.state = "OPERATION ENABLED"
            seen.append(node.state)
            node.sdo["Profile acceleration"].raw = 63662  # 10 rad/s^2 (default: 1.57)
            node.sdo["Target velocity"].raw = 6366        # 1 rad/s at the wheel
            return seen

        assert rt.in_thread(bring_up) == ["SWITCH ON DISABLED", "OPERATION ENABLED"]
        assert rt.can.left.state is State.OPERATION_ENABLED and rt.can.left.mode == 3
        rt.settle(lambda: abs(rt.can.left.actual_velocity() - 1.0) < 2e-3, 0.3)
        assert rt.can.left.actual_velocity() == pytest.approx(1.0, abs=2e-3)
        rt.in_thread(lambda: setattr(node, "state", "SWITCH ON DISABLED"))
        assert rt.can.left.state is State.SWITCH_ON_DISABLED
    finally:
        network.disconnect()


def test_a_missing_drive_heartbeat_is_detected_in_real_time(rt):
    rt.start()
    rt.sched.run_for(0.25)
    rt.can.left.stop_heartbeat()
    rt.settle(lambda: rt.drive.state is DriveState.LOST, 0.3)
    assert rt.drive.state is DriveState.LOST
    (lost,) = [e for e in rt.events if e.kind == "drive_lost"]
    assert lost.payload["cause"] == "heartbeat" and lost.payload["node"] == 1
    assert re.fullmatch(r"left drive \(node 1\): no heartbeat for 0\.\d{3} s",
                        lost.payload["reason"])
    rt.sched.run_for(0.05)
    # since then both drives get a quick stop with zero target
    assert bytes(rt.sent(0x201)[-1].data) == bytes.fromhex("0200 00000000")
    assert bytes(rt.sent(0x202)[-1].data) == bytes.fromhex("0200 00000000")


def test_a_stall_of_the_host_itself_is_not_charged_to_the_drives(rt):
    # a garbage collection of the whole heap stops every thread of the process for
    # 40 ms on a quiet machine, 120 ms on a loaded one: here 65 ms, above the 50 ms
    # TPDO deadline (5 cycles) and below the drives' own 100 ms RPDO deadline
    rt.start()
    rt.drive.command(1.0, 1.0)
    rt.sched.run_for(0.1)
    rt.sched.call_soon(time.sleep, 0.065)
    rt.sched.run_for(0.3)
    assert rt.drive.state is DriveState.ENABLED, [e.payload for e in rt.events]
    assert not [e for e in rt.events if e.kind == "drive_lost"]
    assert rt.drive.host_late >= 0.05
    # a drive that falls silent after the stall is still found out, its silence counted
    # from its last heartbeat
    rt.can.left.stop_heartbeat()
    rt.settle(lambda: rt.drive.state is DriveState.LOST, 0.3)
    (lost,) = [e for e in rt.events if e.kind == "drive_lost"]
    assert lost.payload["cause"] == "heartbeat", lost.payload


def test_a_drive_stops_itself_when_commands_stop_in_real_time(rt):
    rt.start()
    rt.drive.command(2.0, 2.0)
    rt.sched.run_for(0.35)
    rt.drive.close()                 # no more RPDO, SYNC or host heartbeat
    # 100 ms deadline, 2 rad/s at 20 rad/s^2, then the lag
    rt.settle(lambda: abs(rt.can.left.actual_velocity()) < 0.01, 0.3)
    assert rt.can.left.state is State.FAULT
    assert rt.can.left.error_code == ERROR_RPDO_TIMEOUT
    assert rt.can.left.actual_velocity() == pytest.approx(0.0, abs=0.01)
    assert bytes.fromhex("5082 11 0000000000") in [bytes(m.data) for m in rt.sent(0x081)]


def test_a_fault_and_its_reset_in_real_time(rt):
    rt.start()
    rt.can.right.inject_fault()
    rt.settle(lambda: rt.drive.state is DriveState.FAULT, 0.05)
    assert rt.drive.state is DriveState.FAULT
    assert rt.can.right.state is State.FAULT
    rt.start()
    assert rt.drive.state is DriveState.ENABLED
    assert rt.can.right.state is State.OPERATION_ENABLED and rt.can.right.error_code == 0


def test_the_transport_of_the_configuration_and_its_refusals():
    from labbot_core.hw.cantransport import CanTransportError, open_can_transport

    sched = Scheduler(realtime=True)
    config = load_config(overrides={"can.interface": "virtual", "can.channel": "labbot-cfg"})
    transport = open_can_transport(config, sched)
    sniffer = can.Bus("labbot-cfg", interface="virtual")
    try:
        transport.send(0x123, b"\x01\x02")
        msg = sniffer.recv(1.0)
        assert msg is not None and (msg.arbitration_id, bytes(msg.data)) == (0x123, b"\x01\x02")
    finally:
        transport.close()
        sniffer.shutdown()
    network = open_network("virtual", "labbot-cfg")
    try:
        with pytest.raises(ValueError, match="needs a real-time clock"):
            CanopenTransport(network, Scheduler())
    finally:
        network.disconnect()
    bad = load_config(overrides={"can.interface": "socketcan", "can.channel": "nosuchcan7"})
    with pytest.raises(CanTransportError, match="cannot open CAN bus socketcan:nosuchcan7"):
        open_can_transport(bad, sched)
