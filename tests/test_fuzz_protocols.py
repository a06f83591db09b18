"""Hypothesis, structure-aware: LMS-200 telegrams with valid framing and CRC but random
contents, CAN frames of every COB-ID class with random payloads, gyro frames of random
contents, each against an oracle computed here from the protocol documents
(/work/shared/protocols/LMS200.md, the module docstring of labbot_core.hw.can_gyro).
"""

from __future__ import annotations

import math
import struct

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from labbot_core.hw.can_gyro import CanGyro
from labbot_core.hw.cantransport import SchedulerCanBus
from labbot_core.hw.drive import DriveState
from labbot_core.hw.lms200 import telegram as tg
from labbot_core.timing import Scheduler
from tests.fuzz_targets import CAN_CLASSES, HOST_CLASSES, run

SETTINGS = settings(max_examples=60, deadline=None,
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])

# -- LMS-200 ---------------------------------------------------------------------------

#: bytes between telegrams: never STX, ACK or NAK, so the oracle is exact
NOISE = st.binary(max_size=12).map(lambda b: bytes(x for x in b
                                                   if x not in (tg.STX, tg.ACK, tg.NAK)))


@st.composite
def reply_telegram(draw) -> tuple[str, bytes, object]:
    kind = draw(st.sampled_from(["reply", "scan"]))
    if kind == "reply":
        cmd = draw(st.integers(0x80, 0xFF))
        data = draw(st.binary(max_size=60))
        return "reply", tg.reply(cmd, data, draw(st.integers(0, 255))), (cmd, data)
    n = draw(st.sampled_from([0, 1, 101, 181, 361, 401]))
    values = np.array(draw(st.lists(st.integers(0, 0xFFFF), min_size=n, max_size=n)),
                      dtype=np.uint16)
    units = draw(st.sampled_from(list(tg.Units)))
    return "scan", tg.encode_scan_reply(values, units), (values, units)


@st.composite
def lms_stream(draw) -> tuple[list, bytes, int]:
    items = draw(st.lists(st.one_of(reply_telegram(), st.sampled_from(["ack", "nak"])),
                          max_size=8))
    out, noise_total = b"", 0
    for item in items:
        noise = draw(NOISE)
        noise_total += len(noise)
        out += noise + (bytes([tg.ACK]) if item == "ack" else bytes([tg.NAK]) if item == "nak"
                        else item[1])
    return items, out, noise_total


def ranges_by_the_document(raw: np.ndarray, mode: int, units: int) -> np.ndarray:
    """LMS200.md: the low RANGE_BITS bits are the range in the unit; the top 8 codes of the
    mask are error codes (no echo, dazzle...): NaN."""
    bits = {0x00: 13, 0x01: 13, 0x03: 14, 0x05: 15}[mode]
    mask = (1 << bits) - 1
    per_m = {tg.Units.CM: 100.0, tg.Units.MM: 1000.0}[tg.Units(units)]
    out = []
    for v in raw.tolist():
        r = v & mask
        out.append(math.nan if r >= mask - 8 else r / per_m)
    return np.array(out)


@SETTINGS
@given(lms_stream(), st.lists(st.integers(1, 700), min_size=1, max_size=20))
def test_valid_telegrams_in_any_chunks_come_out_exactly(stream, cuts):
    items, data, noise = stream
    dec = tg.Decoder(tg.HOST_ADDRESS)
    got = []
    pos = i = 0
    while pos < len(data):
        n = cuts[i % len(cuts)]
        got += dec.feed(data[pos:pos + n])
        pos += n
        i += 1
    want = [("ack" if it == "ack" else "nak" if it == "nak" else it[1]) for it in items]
    seen = ["ack" if isinstance(x, tg.Ack) else "nak" if isinstance(x, tg.Nak) else x.raw
            for x in got]
    assert seen == want
    assert dec.garbage_bytes == noise and dec.pending == 0
    assert dec.crc_errors == dec.bad_headers == 0
    tels = [x for x in got if isinstance(x, tg.Telegram)]
    for (kind, _raw, content), tel in zip([it for it in items if isinstance(it, tuple)], tels,
                                          strict=True):
        if kind == "reply":
            assert (tel.command, tel.data) == content
            continue
        values, units = content
        for mode in (0x00, 0x01, 0x03, 0x05):
            scan = tg.decode_scan(tel, mode, units)
            assert scan.raw.tolist() == values.tolist()
            assert scan.unit_bits == int(units) & 0x3
            np.testing.assert_array_equal(scan.ranges,
                                          ranges_by_the_document(values, mode, units))


@SETTINGS
@given(lms_stream(), st.integers(0, 10_000), st.integers(1, 255), st.integers(0, 255))
def test_a_corrupted_stream_is_only_ever_counted(stream, where, flip, seed):
    _items, data, _noise = stream
    if data:
        b = bytearray(data)
        b[where % len(b)] ^= flip
        data = bytes(b)
    # the decoder target: every byte counted once, the block decoders raise TelegramError only
    run("lms200_decoder", bytes([0, seed]) + data)


# -- CAN: the CiA 402 drives and the gyro ------------------------------------------------

@st.composite
def can_input(draw) -> bytes:
    """The cia402 target's input: a phase, then frames of every class the host receives
    (each class at least once) with random payloads, gaps and stop/start requests."""
    phase = draw(st.integers(0, 2))
    classes = draw(st.permutations(range(HOST_CLASSES)))
    classes += draw(st.lists(st.integers(0, HOST_CLASSES + 1), max_size=10))
    out = bytes([phase])
    for c in classes:
        payload = draw(st.binary(max_size=8))
        out += bytes([c, len(payload)]) + payload + bytes([draw(st.integers(0, 40))])
    return out


@settings(SETTINGS, max_examples=20)
@given(can_input())
def test_frames_of_every_cob_id_class_with_random_payloads(data):
    result = run("cia402", data)
    if result.known:                        # a reported issue ended the run (KNOWN_CAN)
        return
    host_ids = {base for _name, base, _who in CAN_CLASSES[:HOST_CLASSES]}
    assert {cid & 0x780 for cid, _payload in result.sent if cid > 0x7F} <= host_ids | {0x100}
    assert len(result.sent) >= HOST_CLASSES
    kinds = {e.kind for e in result.events}
    assert all(isinstance(k, str) and k for k in kinds)


@st.composite
def gyro_frames(draw) -> list[bytes]:
    frames = []
    counter = draw(st.integers(0, 255))
    for _ in range(draw(st.integers(0, 25))):
        shape = draw(st.sampled_from(["good", "good", "good", "repeat", "gap", "status",
                                      "value", "length"]))
        rate = draw(st.floats(-5, 5, width=32))
        status = 0x01
        if shape == "good":
            counter = (counter + 1) & 0xFF
        elif shape == "gap":
            counter = (counter + draw(st.integers(2, 9))) & 0xFF
        elif shape == "status":
            status = draw(st.integers(0, 255))
        elif shape == "value":
            rate = draw(st.sampled_from([math.inf, -math.inf, math.nan]))
        frame = struct.pack("<fBB2x", rate, counter, status)
        if shape == "length":
            frame = frame[:draw(st.integers(0, 7))]   # a classic CAN frame has at most 8
        frames.append(frame)
    return frames


@SETTINGS
@given(gyro_frames())
def test_gyro_frames_against_the_documented_rules(frames):
    clock = Scheduler()
    bus = SchedulerCanBus(clock)
    host, node = bus.connect("host"), bus.connect("gyro")
    gyro = CanGyro(clock, host, can_id=0x190)
    readings = []
    gyro.add_listener(readings.append)
    gyro.start()
    for f in frames:
        node.send(0x190, f)
        clock.run_for(0.01)
    # the module docstring's rules, applied here
    want, last = [], None
    counts = {"bad_length": 0, "bad_status": 0, "bad_value": 0, "repeated": 0}
    for f in frames:
        if len(f) != 8:
            counts["bad_length"] += 1
            continue
        rate, counter, status = struct.unpack("<fBB2x", f)
        if status & 0x07 != 0x01:
            counts["bad_status"] += 1
        elif not math.isfinite(rate):
            counts["bad_value"] += 1
        elif last is not None and counter == last:
            counts["repeated"] += 1
        else:
            last = counter
            want.append(rate)
    assert [r.rate for r in readings] == want
    assert {k: gyro.counters[k] for k in counts} == counts
    gyro.stop()


def test_a_second_start_before_the_sdo_answer_takes_over_the_first():
    # found by hypothesis through the cia402 target (start twice, no fuzzed frame at all):
    # SdoClient._finish set the result of the request future the second start() had
    # cancelled, InvalidStateError out of the scheduler; now the second start runs on
    from labbot_core.events import EventBus
    from labbot_core.hw.cia402 import Cia402Drive
    from labbot_core.sim.drive_node import build_emulated_can
    from tests.fuzz_targets import _can_config

    config = _can_config()
    clock = Scheduler()
    can = build_emulated_can(clock, config, rate_source=lambda t: 0.1, mode="accelerated")
    drive = Cia402Drive.from_config(clock, can.host, config, events=EventBus(clock))
    try:
        first = drive.start()
        clock.run_for(0.0)
        second = drive.start()
        clock.run_for(2.0)
        assert first.done() and second.done()
        assert second.exception() is None
        assert drive.state is DriveState.ENABLED
    finally:
        drive.close()
        can.close()
