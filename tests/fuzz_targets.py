"""The fuzz targets: every parser of outside input as a function of bytes, with its allowed errors.

One registry, :data:`TARGETS` (name -> :class:`Target`), used by

* ``bench/fuzz.py``: atheris (coverage-guided) on each target for N seconds;
* ``tests/test_fuzz_atheris.py``: a bounded atheris run of every target;
* ``tests/test_fuzz_corpus.py``: every file of ``tests/fuzz_corpus/<target>/``
  (the inputs of crashes found, kept as regression tests) and every seed;
* the hypothesis tests (``tests/test_fuzz_*.py``), which build structured
  inputs and run them through the same targets.

"No input may raise anything but the documented errors": a target's
:attr:`Target.run` raises nothing for an input the code handles (accepted,
or refused with one of :attr:`Target.allowed`, whose problems are checked to
name the file and a line that exists); anything else it raises is a crash.
An allowed error that is malformed (no problems, a problem naming another
file or a line past the end) is raised as :class:`FuzzFailure`, also a crash,
and so is a warning (raised as an error, as the test suite's
``filterwarnings = ["error"]`` does).

Inputs are the bytes of a file for the file parsers (written to a private
temporary directory and read through the public ``load_*`` function, so the
decoding of the bytes is fuzzed too); a few files packed into one input for
the directory readers (:func:`pack_files`); and byte-coded event sequences
for the protocol targets (a scripted LMS-200 on the driver's transport, CAN
frames of every COB-ID class on the emulated bus), read with :class:`Reader`
so that exhausted input always means "the well-behaved default".

This module is outside ``labbot_core`` on purpose: the core never imports
atheris or anything here.
"""

from __future__ import annotations

import atexit
import math
import os
import random
import re
import shutil
import tempfile
import warnings
from collections.abc import Callable, Iterable, Iterator
from contextlib import contextmanager, suppress
from dataclasses import dataclass
from functools import cache
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent
CORPUS = ROOT / "tests" / "fuzz_corpus"

__all__ = ["CORPUS", "TARGETS", "FuzzFailure", "Reader", "Target", "pack_files", "run"]


class FuzzFailure(AssertionError):
    """A target's invariant broke, or an allowed error was malformed: always a crash."""


@dataclass(frozen=True)
class Target:
    """One fuzz target: ``run(data)`` raises only for a crash; ``allowed`` is what it tolerates."""

    name: str
    run: Callable[[bytes], Any]
    #: the documented errors the code under test may raise for bad input (checked inside run)
    allowed: tuple[str, ...]
    doc: str
    seeds: Callable[[], list[bytes]]
    #: the modules whose coverage guides atheris (prefixes; the code under test)
    cover: tuple[str, ...] = ()


def run(name: str, data: bytes) -> Any:
    """Run target ``name`` on ``data``; raises only for a crash (returns what it saw)."""
    return TARGETS[name].run(data)


# -- the private working directory -------------------------------------------------

_WORK: Path | None = None


def work_dir() -> Path:
    """This process's scratch directory (``LABBOT_FUZZ_WORK`` or a new temporary one)."""
    global _WORK
    if _WORK is None:
        base = os.environ.get("LABBOT_FUZZ_WORK")
        if base:
            _WORK = Path(tempfile.mkdtemp(prefix=f"w{os.getpid()}-", dir=base))
        else:
            _WORK = Path(tempfile.mkdtemp(prefix="labbot-fuzz-"))
            atexit.register(shutil.rmtree, _WORK, True)
    return _WORK


def _fresh(sub: str) -> Path:
    d = work_dir() / sub
    if d.exists():
        shutil.rmtree(d)
    d.mkdir(parents=True)
    return d


def _write(sub: str, name: str, data: bytes) -> Path:
    path = _fresh(sub) / name
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(data)
    return path


# -- checking the documented errors ------------------------------------------------

def _line_count(data: bytes) -> int:
    """Lines of ``data`` as an editor counts them (``\\n``, ``\\r\\n`` and a lone ``\\r``)."""
    text = data.decode("utf-8", "replace").replace("\r\n", "\n").replace("\r", "\n")
    return text.count("\n") + 1


def check_problems(problems: Iterable[Any], files: dict[str, bytes], what: str) -> None:
    """Every problem names one of ``files``, a message, and a line that exists there."""
    for p in problems:
        text = str(p)
        if p.file not in files:
            raise FuzzFailure(f"{what}: problem names {p.file!r}, not one of the input files: "
                              f"{text}")
        if not p.message or not p.message.strip():
            raise FuzzFailure(f"{what}: problem without a message: {text!r}")
        if p.line is not None and not 1 <= p.line <= _line_count(files[p.file]):
            raise FuzzFailure(f"{what}: problem on line {p.line} of a file of "
                              f"{_line_count(files[p.file])} lines: {text}")
        if p.column is not None and p.column < 1:
            raise FuzzFailure(f"{what}: problem at column {p.column}: {text}")


@contextmanager
def documented(errors: tuple[type[BaseException], ...], files: dict[str, bytes],
               what: str) -> Iterator[None]:
    """Tolerate ``errors`` (InputError kinds) if their problems are well-formed."""
    try:
        yield
    except errors as exc:
        problems = getattr(exc, "problems", None)
        if not problems:
            raise FuzzFailure(f"{what}: {type(exc).__name__} without file/line problems: "
                              f"{exc}") from exc
        check_problems(problems, files, what)


# -- the file parsers --------------------------------------------------------------

def _text_file(data: bytes) -> str:
    return data.decode("utf-8", "replace")


def fuzz_script(data: bytes) -> None:
    """A sequence script (``*.seq``) through :func:`load_script`."""
    from labbot_core.script.parser import ScriptSyntaxError, load_script

    path = _write("script", "fuzzed.seq", data)
    files = {str(path): data}
    with documented((ScriptSyntaxError,), files, "load_script"):
        script = load_script(path)
        lines = _line_count(data)
        for st in script.statements:
            if not 1 <= st.line <= lines:
                raise FuzzFailure(f"statement on line {st.line} of {lines}: {st.text!r}")
            if not all(math.isfinite(v) for v in statement_numbers(st.args)):
                raise FuzzFailure(f"line {st.line}: accepted a number that is not finite: "
                                  f"{st.text!r}")


def statement_numbers(args: Iterable[Any]) -> Iterator[float]:
    """Every number in a statement's arguments (quantities, coordinates, force limits)."""
    from labbot_core.script.syntax import Condition, Coords, Quantity

    for a in args:
        if isinstance(a, Quantity):
            yield a.value
        elif isinstance(a, Coords):
            yield from a.values
        elif isinstance(a, Condition):
            yield a.condition.value
        elif isinstance(a, tuple):
            yield from statement_numbers(a)


def fuzz_transforms(data: bytes) -> None:
    """A named-transform file (``transforms/*.trsf``) through :func:`load_transforms`."""
    from labbot_core.script.transforms import TRANSFORM_DIR, load_transforms

    path = _write("transforms", f"{TRANSFORM_DIR}/fuzzed.trsf", data)
    found, problems = load_transforms(path.parent.parent)
    check_problems(problems, {str(path): data}, "load_transforms")
    for nt in found.values():
        if not all(math.isfinite(float(v)) for v in nt.value.m.flat):
            raise FuzzFailure(f"transform {nt.name} (line {nt.line}) is not finite: {nt.value.m}")


def fuzz_sequence(data: bytes) -> None:
    """The sequence file (``sequence.txt``) through :func:`load_sequence`."""
    from labbot_core.errors import InputError
    from labbot_core.script.sequence import SEQUENCE_FILE, load_sequence

    path = _write("sequence", SEQUENCE_FILE, data)
    with documented((InputError,), {str(path): data}, "load_sequence"):
        for step in load_sequence(path.parent):
            if step.seconds is not None and not (math.isfinite(step.seconds)
                                                 and step.seconds >= 0):
                raise FuzzFailure(f"line {step.line}: accepted a wait of {step.seconds} s")


def fuzz_map(data: bytes) -> None:
    """A lab map (TOML) through :func:`load_map`."""
    from labbot_core.errors import MapError
    from labbot_core.planning import load_map

    path = _write("map", "fuzzed.toml", data)
    with documented((MapError,), {str(path): data}, "load_map"):
        load_map(path)


def fuzz_config(data: bytes) -> None:
    """A robot configuration (TOML) through :func:`load_config`; ``map.toml`` lies beside it."""
    from labbot_core.config import load_config
    from labbot_core.errors import ConfigError

    path = _write("config", "robot.toml", data)
    shutil.copyfile(ROOT / "maps" / "biolab.toml", path.parent / "map.toml")
    with documented((ConfigError,), {str(path): data}, "load_config"):
        load_config(path)


def fuzz_colours(data: bytes) -> None:
    """The vision colour file (``vision/colours.toml``) through :func:`load_colours`."""
    from labbot_core.vision.colours import load_colours
    from labbot_core.vision.errors import VisionFileError

    path = _write("colours", "colours.toml", data)
    with documented((VisionFileError,), {str(path): data}, "load_colours"):
        for name in load_colours(path):
            if not re.fullmatch(r"[a-z][a-z0-9_]*", name):
                raise FuzzFailure(f"accepted the colour name {name!r}")


#: colours a model may name in the model target
MODEL_COLOURS = ("red", "green", "blue", "yellow", "orange", "violet")


def fuzz_model(data: bytes) -> None:
    """A vision device model (``vision/models/centrifuge.toml``) through :func:`load_model`."""
    from labbot_core.vision.errors import VisionFileError
    from labbot_core.vision.models import load_model

    path = _write("model", "centrifuge.toml", data)
    with documented((VisionFileError,), {str(path): data}, "load_model"):
        load_model(path, MODEL_COLOURS)


# -- directory readers: several files packed in one input -------------------------

#: a part of a packed input starts with this line, then the file name
PART = b"%% "
_SAFE = re.compile(rb"[^A-Za-z0-9_]")


def pack_files(files: dict[str, bytes]) -> bytes:
    """The packed form of ``{relative name: content}`` (see :func:`unpack_files`)."""
    return b"".join(PART + name.encode() + b"\n" + content + (b"" if content.endswith(b"\n")
                                                              else b"\n")
                    for name, content in files.items())


def _place(name: bytes) -> str | None:
    """Where a packed file goes in a scripts directory (None: no such kind of file)."""
    name = name.strip()
    stem, _, ext = name.rpartition(b".")
    stem = _SAFE.sub(b"", stem.rpartition(b"/")[2])[:40].decode() or "x"
    fixed = {b"attributes.txt": "attributes.txt", b"functions.txt": "functions.txt",
             b"sequence.txt": "sequence.txt", b"colours.toml": "vision/colours.toml"}
    base = name.rpartition(b"/")[2]
    if base in fixed:
        return fixed[base]
    if ext == b"seq":
        return f"seq/{stem}.seq"
    if ext == b"trsf":
        return f"transforms/{stem}.trsf"
    if ext == b"toml":
        return f"vision/models/{stem}.toml"
    return None


def unpack_files(data: bytes) -> dict[str, bytes]:
    """``%% NAME`` lines split ``data`` into files; names are reduced to safe ones."""
    files: dict[str, bytes] = {}
    chunks = (b"\n" + data).split(b"\n" + PART)
    for chunk in chunks[1:]:
        name, _, content = chunk.partition(b"\n")
        place = _place(name)
        if place is not None and place not in files:
            files[place] = content
    return files


def _write_tree(sub: str, files: dict[str, bytes]) -> tuple[Path, dict[str, bytes]]:
    root = _fresh(sub)
    out = {}
    for rel, content in files.items():
        path = root / rel
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_bytes(content)
        out[str(path)] = content
    return root, out


def fuzz_tables(data: bytes) -> None:
    """The state machine's tables (``attributes.txt``, ``functions.txt``) through
    :func:`load_tables`."""
    from labbot_core.statemachine.tables import TablesError, load_tables

    files = {k: v for k, v in unpack_files(data).items()
             if k in ("attributes.txt", "functions.txt")}
    root, written = _write_tree("tables", files)
    for name in ("attributes.txt", "functions.txt"):
        written.setdefault(str(root / name), b"")  # a missing file is a problem without a line
    with documented((TablesError,), written, "load_tables"):
        tables = load_tables(root)
        state = tables.initial_state()
        for rule in tables.functions.values():
            for attr, value in [*rule.requires.items(), *rule.changes.items()]:
                if attr not in state or value not in tables.attributes[attr].values:
                    raise FuzzFailure(f"function {rule.name} accepted {attr}={value}")


def fuzz_check(data: bytes) -> None:
    """A whole scripts directory through ``labbot check``'s :func:`check_dir`, and one
    function's invocation check (:func:`check_function`)."""
    from labbot_core.script.checker import check_dir, check_function

    root, written = _write_tree("check", unpack_files(data))
    for name in ("attributes.txt", "functions.txt"):
        written.setdefault(str(root / name), b"")
    report = check_dir(root)
    check_problems(report.problems, written, "check_dir")
    scripts = sorted(p.stem for p in (root / "seq").glob("*.seq")) if (root / "seq").is_dir() \
        else []
    if scripts:
        _lib, _scripts, problems = check_function(root, scripts[0])
        check_problems(problems, written, "check_function")


# -- byte-coded event sequences ----------------------------------------------------

class Reader:
    """Reads a fuzz input as numbers and byte strings; past its end it reads zeros."""

    def __init__(self, data: bytes) -> None:
        self.data = data
        self.pos = 0

    @property
    def left(self) -> int:
        return len(self.data) - self.pos

    def u8(self) -> int:
        if self.pos >= len(self.data):
            return 0
        self.pos += 1
        return self.data[self.pos - 1]

    def u16(self) -> int:
        return self.u8() | self.u8() << 8

    def take(self, n: int) -> bytes:
        out = self.data[self.pos:self.pos + n]
        self.pos += len(out)
        return out


# -- LMS-200: the stream decoder ----------------------------------------------------

def fuzz_lms200_decoder(data: bytes) -> None:
    """Arbitrary bytes in arbitrary chunks into :class:`Decoder`; every telegram it yields into
    :func:`decode_scan` (every measuring mode and unit), the status and configuration blocks.

    The decoder may raise nothing; every byte fed must be counted exactly once (telegram,
    ACK/NAK, garbage, or pending). The block decoders may raise only ``TelegramError``.
    """
    from labbot_core.hw.lms200 import telegram as tg

    r = Reader(data)
    head = r.u8()
    address = tg.HOST_ADDRESS if head & 1 == 0 else tg.SCANNER_ADDRESS
    acks = (None, True, False)[(head >> 1) % 3]
    dec = tg.Decoder(address, acks=acks)
    rng = random.Random(r.u8())
    stream = r.take(r.left)
    fed = 0
    items: list[Any] = []
    pos = 0
    as_type = (bytes, bytearray, memoryview)
    while pos < len(stream):
        n = rng.choice((1, 2, 3, 7, 64, 600, 2000))
        chunk = stream[pos:pos + n]
        pos += len(chunk)
        fed += len(chunk)
        items += dec.feed(rng.choice(as_type)(chunk))
        if rng.random() < 0.05:
            items += dec.abandon()
    while dec.pending:
        before = dec.pending
        items += dec.abandon()
        if dec.pending >= before:
            raise FuzzFailure(f"abandon() did not shrink the pending bytes ({before})")
    tel_bytes = sum(len(t.raw) for t in items if isinstance(t, tg.Telegram))
    counted = tel_bytes + dec.acks + dec.naks + dec.garbage_bytes + dec.pending
    if counted != fed:
        raise FuzzFailure(f"fed {fed} bytes, counted {counted}: {dec.counts()}")
    if dec.telegrams != sum(isinstance(t, tg.Telegram) for t in items):
        raise FuzzFailure(f"telegram counter {dec.telegrams} != telegrams yielded")
    for t in items:
        if not isinstance(t, tg.Telegram):
            continue
        if t.raw[0] != tg.STX or t.address != address or len(t.raw) < 6:
            raise FuzzFailure(f"malformed telegram yielded: {t.raw.hex()}")
        for mode in tg.RANGE_BITS:
            for units in tg.Units:
                with suppress(tg.TelegramError):
                    tg.decode_scan(t, mode, units)
        for block in (tg.StatusBlock.decode, tg.DeviceConfig):
            with suppress(tg.TelegramError):
                block(t.data)


# -- LMS-200: the driver against a scripted scanner ----------------------------------

_DEVICE_TYPE = b"LMS200;30106"


def _correct_reply(req: Any, state: dict[str, Any]) -> bytes:
    """What a well-behaved LMS-200 answers to request telegram ``req`` (reply frame only)."""
    from labbot_core.hw.lms200 import telegram as tg

    cmd, d = req.command, req.data
    if cmd == tg.Cmd.MODE:
        return tg.reply(0xA0, b"\x00")
    if cmd == tg.Cmd.DEVICE_TYPE:
        return tg.reply(0xBA, _DEVICE_TYPE)
    if cmd == tg.Cmd.READ_CONFIG:
        return tg.reply(0xF4, state["config"])
    if cmd == tg.Cmd.WRITE_CONFIG:
        state["config"] = bytes(d[:tg.CONFIG_LENGTH]).ljust(tg.CONFIG_LENGTH, b"\0")
        return tg.reply(0xF7, b"\x01" + state["config"])
    if cmd == tg.Cmd.VARIANT:
        return tg.reply(0xBB, b"\x01" + bytes(d[:4]))
    if cmd == tg.Cmd.STATUS:
        block = tg.StatusBlock("V02.10", 0x25, 0, 0x01, 180, 1.0, 500000, 0x01)
        return tg.reply(0xB1, block.encode())
    if cmd == tg.Cmd.SCAN:
        return tg.encode_scan_reply(state["values"], tg.Units.MM)
    return tg.reply(tg.INCORRECT_COMMAND, b"")


def _chunks(data: bytes, r: Reader) -> list[bytes]:
    out = []
    while data:
        n = 1 + r.u8() % 16
        out.append(data[:n])
        data = data[n:]
    return out


@dataclass
class DriverRun:
    """What :func:`fuzz_lms200_driver` saw: the driver, its start's error, scans delivered,
    and the raw values of every good scan telegram the scripted scanner streamed."""

    driver: Any
    start_error: BaseException | None
    scans: list[Any]
    streamed: list[Any]


def fuzz_lms200_driver(data: bytes) -> DriverRun:
    """The :class:`Lms200` driver's start-up and stream against a scanner scripted by the input.

    For each request the driver writes, one op byte picks the answer: correct (also when the
    input is exhausted), correct in chunks, NAK, silence, 0x92, the right reply code with
    fuzzed data, a fuzzed reply code, garbage before the correct reply. Once streaming,
    the rest of the input is scans (good, fuzzed count, bad CRC, chunked), garbage, stray
    telegrams and status requests. The start may fail only with ``LaserError``; nothing may
    raise out of the scheduler, and a status request may fail only with ``LaserError``.
    """
    import numpy as np

    from labbot_core.geometry import Pose2D
    from labbot_core.hw.lms200 import DirectTransport, LaserError, Lms200
    from labbot_core.hw.lms200 import telegram as tg
    from labbot_core.timing import Scheduler

    r = Reader(data)
    flags = r.u8()
    clock = Scheduler()
    transport = DirectTransport(clock, port="fuzz")
    resolution = (1.0, 0.5)[flags & 1]
    mode = (0x01, 0x03, 0x05)[(flags >> 1) % 3]
    config = tg.DeviceConfig.factory_default()
    if flags & 0x10:
        config = config.replace(measuring_mode=mode, units=tg.Units.MM)
    driver = Lms200("fuzz", clock, Pose2D(0.0, 0.0, 0.0), transport, resolution_deg=resolution,
                    baud=(500000, 38400)[(flags >> 3) & 1], measuring_mode=mode,
                    request_timeout=0.05)
    n_values = driver.n_values
    state: dict[str, Any] = {"config": config.raw, "streaming": False,
                             "values": np.zeros(n_values, dtype=np.uint16)}
    requests = tg.Decoder(tg.SCANNER_ADDRESS)
    futures: list[Any] = []
    scans: list[Any] = []
    streamed: list[Any] = []
    driver.add_listener(scans.append)
    later = clock.call_later

    def send(delay: float, chunk: bytes) -> None:
        later(delay, transport.to_host, chunk)

    def answer(req: Any) -> None:
        op = r.u8() % 8 if r.left else 0
        good = bytes([tg.ACK]) + _correct_reply(req, state)
        if op == 0:
            send(0.001, good)
        elif op == 1:
            for i, c in enumerate(_chunks(good, r)):
                send(0.001 * (i + 1), c)
        elif op == 2:
            send(0.001, bytes([tg.NAK]))
        elif op == 3:
            pass
        elif op == 4:
            send(0.001, bytes([tg.ACK]) + tg.reply(tg.INCORRECT_COMMAND, b""))
        elif op == 5:
            send(0.001, bytes([tg.ACK]) + tg.reply(req.command + 0x80, r.take(r.u8()), r.u8()))
        elif op == 6:
            send(0.001, bytes([tg.ACK]) + tg.reply(0x80 | r.u8(), r.take(r.u8()), r.u8()))
        else:
            send(0.001, r.take(r.u8()) + good)
        if req.command == tg.Cmd.MODE and req.data[:1] == bytes([tg.Mode.STREAM_ALL]):
            state["streaming"] = True

    def peer(raw: bytes) -> None:
        for item in requests.feed(raw):
            if isinstance(item, tg.Telegram):
                answer(item)

    transport.attach(peer)
    start = driver.start()
    clock.run_until(60.0)
    if not start.done():
        raise FuzzFailure("the start neither ended nor failed within 60 s")
    exc = start.exception()
    if exc is not None and not isinstance(exc, LaserError):
        raise FuzzFailure(f"start failed with {type(exc).__name__}: {exc}") from exc
    if exc is None and driver.state != "streaming":
        raise FuzzFailure(f"start succeeded but the state is {driver.state}")
    t = 0.0
    while exc is None and r.left:
        op = r.u8() % 7
        t += 0.013
        if op == 0:
            raw = r.take(2 * n_values)
            values = np.frombuffer(raw.ljust(2 * n_values, b"\0"), dtype="<u2")
            streamed.append(values)
            send(t, tg.encode_scan_reply(values, tg.Units.MM))
        elif op == 1:
            count = r.u16() & 0x3FF
            word = bytes([count & 0xFF, (count >> 8) | 0x40])
            send(t, tg.reply(0xB0, word + r.take(r.u16() % 800)))
        elif op == 2:
            send(t, r.take(1 + r.u8()))
        elif op == 3:
            good = bytearray(tg.encode_scan_reply(state["values"], tg.Units.MM))
            i = r.u16() % len(good)
            good[i] ^= 1 + r.u8() % 255
            send(t, bytes(good))
        elif op == 4:
            send(t, tg.reply(r.u8() | 0x80, r.take(r.u8()), r.u8()))
        elif op == 5:
            good = tg.encode_scan_reply(state["values"], tg.Units.MM)
            streamed.append(state["values"])
            for i, c in enumerate(_chunks(good, r)):
                send(t + 1e-5 * i, c)
        else:
            def ask() -> None:
                futures.append(driver.request_status())
            later(t, ask)
    clock.run_until(clock.now() + t + 2.0)
    for fut in futures:
        if not fut.done():
            raise FuzzFailure("a status request neither ended nor failed")
        e = fut.exception()
        if e is not None and not isinstance(e, LaserError):
            raise FuzzFailure(f"status request failed with {type(e).__name__}: {e}") from e
    driver.stop()
    clock.run_until(clock.now() + 1.0)
    counts = driver.incident_counts()
    if any(v < 0 for v in counts.values()):
        raise FuzzFailure(f"negative counter: {counts}")
    return DriverRun(driver, exc, scans, streamed)


# -- CAN: the CiA 402 drives and the gyro on the emulated bus ------------------------

@cache
def _can_config() -> Any:
    from labbot_core.config import load_config
    return load_config()


#: COB-ID classes on the bus: (name, base, whose id is added: left/right drive, host, or
#: none; "gyro" is the gyro's own id). First those the host receives, then those the drives do
CAN_CLASSES: tuple[tuple[str, int, str], ...] = (
    ("tpdo1 left", 0x180, "left"), ("tpdo1 right", 0x180, "right"),
    ("heartbeat left", 0x700, "left"), ("heartbeat right", 0x700, "right"),
    ("emcy left", 0x080, "left"), ("emcy right", 0x080, "right"),
    ("sdo response left", 0x580, "left"), ("sdo response right", 0x580, "right"),
    ("gyro", 0, "gyro"),
    ("nmt", 0x000, ""), ("sync", 0x080, ""),
    ("rpdo1 left", 0x200, "left"), ("rpdo1 right", 0x200, "right"),
    ("sdo request left", 0x600, "left"), ("sdo request right", 0x600, "right"),
    ("heartbeat host", 0x700, "host"),
)


def class_ids(left: int, right: int, host: int, gyro: int) -> list[int]:
    """The COB-ID of each of :data:`CAN_CLASSES` for these node IDs."""
    add = {"left": left, "right": right, "host": host, "gyro": gyro, "": 0}
    return [base + add[who] for _name, base, who in CAN_CLASSES]


#: how many of :data:`CAN_CLASSES` the host receives
HOST_CLASSES = 9


def can_frames(r: Reader, ids: list[int], avoid: frozenset[int] = frozenset()
               ) -> Iterator[tuple[int, bytes, float]]:
    """``(can_id, data, dt)`` records: a class byte (past the classes: an 11-bit id not in
    ``avoid``), a length byte (0 to 8), the data, a gap byte (0.5 ms steps)."""
    while r.left:
        c = r.u8()
        can_id = ids[c] if c < len(ids) else (c << 8 | r.u8()) & 0x7FF
        if can_id in avoid:
            can_id = ids[0]
        data = r.take(r.u8() % 9)
        dt = r.u8() * 0.0005
        yield can_id, data, dt


@dataclass
class CanRun:
    """What :func:`fuzz_cia402` saw: the drive and gyro drivers, the events, the frames sent
    by the fuzzing station (``(can_id, data)``), the drive's state before them."""

    drive: Any
    gyro: Any
    events: list[Any]
    sent: list[tuple[int, bytes]]
    state_before: Any
    #: a KNOWN_CAN issue the run ended on (None: none)
    known: str | None = None


#: crashes found by fuzzing in code this work may not change (reported to the lead), by the
#: function they raise from; the run ends there and is not counted as a crash, so that the
#: fuzzer can go on. Each has a strict xfail test (tests/test_fuzz_protocols.py).
KNOWN_CAN: dict[tuple[str, str], str] = {
    # none now; SdoClient._finish completing a request future a new start() had cancelled
    # (InvalidStateError out of the scheduler) was fixed in hw/cantransport/sdo.py
}


def _known_can(exc: BaseException) -> str | None:
    import traceback

    frames = traceback.extract_tb(exc.__traceback__)
    for f in reversed(frames):
        want = KNOWN_CAN.get((Path(f.filename).name, f.name))
        if want == type(exc).__name__:
            return f"{want} in {Path(f.filename).name}:{f.name}"
    return None


def fuzz_cia402(data: bytes) -> CanRun:
    """Fuzzed frames of every COB-ID class the host receives (TPDO1, heartbeat, EMCY, SDO
    response of each drive, the gyro's, any other id), from a third station on the emulated
    CAN bus while the real :class:`Cia402Drive` (and :class:`CanGyro`) run against the
    emulated drives: before a start, during one, or once both drives are OPERATION ENABLED.
    Ops can also ask for a stop or a start. Nothing may raise out of the scheduler; a start
    or a stop may fail only with ``DriveSequenceError``, a gyro start only with ``GyroError``.

    Frames the drives receive (NMT, SYNC, RPDO1, SDO requests, the host's heartbeat) are left
    out: they would fuzz the emulator, not the driver (and canopen's ``SdoServer`` in the
    emulated node raises ``struct.error`` on an empty SDO request; see docs/RELIABILITY.md).
    """
    from labbot_core.events import EventBus
    from labbot_core.hw.can_gyro import CanGyro, GyroError
    from labbot_core.hw.cia402 import Cia402Drive, DriveSequenceError
    from labbot_core.sim.drive_node import build_emulated_can
    from labbot_core.timing import Scheduler

    config = _can_config()
    r = Reader(data)
    phase = r.u8() % 3
    clock = Scheduler()
    bus = EventBus(clock)
    events: list[Any] = []
    bus.subscribe(events.append)
    sent: list[tuple[int, bytes]] = []
    can = build_emulated_can(clock, config, rate_source=lambda t: 0.1, mode="accelerated")
    drive = Cia402Drive.from_config(clock, can.host, config, events=bus)
    gyro = CanGyro.from_config(clock, can.host, config, events=bus)
    futures: list[tuple[Any, tuple[type[BaseException], ...]]] = [(gyro.start(), (GyroError,))]
    every = class_ids(drive.axes[0].node_id, drive.axes[1].node_id, drive.params.host_node,
                      gyro.can_id)
    ids, to_drives = every[:HOST_CLASSES], frozenset(every[HOST_CLASSES:])
    fuzzer = can.bus.connect("fuzzer")
    if phase == 1:
        clock.run_until_complete(drive.start(), timeout=5.0)
    elif phase == 2:
        futures.append((drive.start(), (DriveSequenceError,)))
    state_before = drive.state
    try:
        for can_id, payload, dt in can_frames(r, [*ids, -1, -2], to_drives):
            if can_id == -1:
                futures.append((drive.stop(), (DriveSequenceError,)))
            elif can_id == -2:
                futures.append((drive.start(), (DriveSequenceError,)))
            else:
                fuzzer.send(can_id, payload)
                sent.append((can_id, payload))
            clock.run_for(dt)
        clock.run_for(0.6)  # past the heartbeat and step timeouts
    except Exception as exc:
        known = _known_can(exc)
        if known is None:
            raise
        drive.close()
        gyro.stop()
        can.close()
        return CanRun(drive, gyro, events, sent, state_before, known)
    for fut, allowed in futures:
        if not fut.done() or fut.cancelled():
            continue
        e = fut.exception()
        if e is not None and not isinstance(e, allowed):
            raise FuzzFailure(f"a drive/gyro future failed with {type(e).__name__}: {e}") from e
    drive.close()
    gyro.stop()
    can.close()
    return CanRun(drive, gyro, events, sent, state_before)


def fuzz_can_gyro(data: bytes) -> None:
    """Fuzzed frames on the gyro's identifier (and others) into :class:`CanGyro` alone, with
    its stale-data check running. Nothing may raise; the start may fail only with
    ``GyroError``; every frame must be counted as a sample, a repeat or a drop."""
    from labbot_core.hw.can_gyro import CanGyro, GyroError
    from labbot_core.hw.cantransport import SchedulerCanBus
    from labbot_core.timing import Scheduler

    clock = Scheduler()
    bus = SchedulerCanBus(clock)
    host, other = bus.connect("host"), bus.connect("gyro")
    gyro = CanGyro(clock, host, can_id=0x190)
    readings: list[Any] = []
    gyro.add_listener(readings.append)
    start = gyro.start()
    r = Reader(data)
    frames = 0
    for can_id, payload, dt in can_frames(r, [0x190, 0x190, 0x190, 0x191]):
        other.send(can_id, payload)
        frames += can_id == 0x190
        clock.run_for(dt + bus.latency)
    clock.run_for(1.0)
    e = start.exception() if start.done() else None
    if e is not None and not isinstance(e, GyroError):
        raise FuzzFailure(f"gyro start failed with {type(e).__name__}: {e}") from e
    c = gyro.counters
    counted = len(readings) + sum(c[k] for k in ("repeated", "bad_length", "bad_status",
                                                 "bad_value"))
    if counted != frames:
        raise FuzzFailure(f"{frames} gyro frames, {counted} counted: {dict(c)}")
    for reading in readings:
        if not math.isfinite(reading.rate):
            raise FuzzFailure(f"a non-finite rate was delivered: {reading}")
    gyro.stop()


# -- the JSON-RPC server (issue 8): in tests/fuzz_server.py --------------------------

def _server(name: str) -> Callable[[bytes], Any]:
    def run_server_target(data: bytes) -> Any:
        from tests import fuzz_server
        return getattr(fuzz_server, name)(data)
    run_server_target.__name__ = name
    return run_server_target


def _server_seeds(name: str) -> Callable[[], list[bytes]]:
    def seeds() -> list[bytes]:
        from tests import fuzz_server
        return getattr(fuzz_server, name)()
    return seeds


# -- seeds ---------------------------------------------------------------------------

def _files(pattern: str) -> list[bytes]:
    return [p.read_bytes() for p in sorted(ROOT.glob(pattern))]


def _corpus(name: str) -> list[bytes]:
    d = CORPUS / name
    return [p.read_bytes() for p in sorted(d.iterdir()) if p.is_file()] if d.is_dir() else []


def _seed_tables() -> list[bytes]:
    s = ROOT / "scripts"
    return [pack_files({"attributes.txt": (s / "attributes.txt").read_bytes(),
                        "functions.txt": (s / "functions.txt").read_bytes()})]


def _seed_check() -> list[bytes]:
    s = ROOT / "scripts"
    base = {"attributes.txt": (s / "attributes.txt").read_bytes(),
            "functions.txt": (s / "functions.txt").read_bytes()}
    out = []
    subs = {p.name: p.read_bytes() for p in sorted((s / "seq" / "sub").glob("*.seq"))}
    trsf = {p.name: p.read_bytes() for p in sorted((s / "transforms").glob("*.trsf"))}
    vision = {"colours.toml": (s / "vision" / "colours.toml").read_bytes(),
              "storage.toml": (s / "vision" / "models" / "storage.toml").read_bytes()}
    for p in sorted((s / "seq" / "functions").glob("*.seq"))[:6]:
        out.append(pack_files({**base, p.name: p.read_bytes(), **subs, **trsf, **vision}))
    return out


def _default_toml(value: Any) -> str | None:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int | float):
        return repr(value)
    if isinstance(value, str):
        return '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(value, list | tuple):
        parts = [_default_toml(v) for v in value]
        return None if None in parts else "[" + ", ".join(parts) + "]"  # type: ignore[arg-type]
    return None


def config_seed() -> bytes:
    """Every registered section and key with its default value: a complete robot file."""
    from labbot_core.config.loader import _import_sections
    from labbot_core.config.schema import registry

    _import_sections()
    lines = []
    for name, section in sorted(registry.sections.items()):
        lines.append(f"[{name}]")
        for key in section.keys.values():
            value = "map.toml" if key.kind == "path" else key.default
            text = _default_toml(value)
            if text is not None:
                lines.append(f"{key.name} = {text}")
        lines.append("")
    return "\n".join(lines).encode()


def _seed_config() -> list[bytes]:
    return [config_seed(), b'[robot]\nmap = "map.toml"\n']


def _seed_model() -> list[bytes]:
    out = []
    for data in _files("scripts/vision/models/*.toml"):
        out.append(re.sub(rb'device = "\w+"', b'device = "centrifuge"', data))
    return out


def _seed_decoder() -> list[bytes]:
    import numpy as np

    from labbot_core.hw.lms200 import telegram as tg

    scan = tg.encode_scan_reply(np.arange(181, dtype=np.uint16) * 40 | 0x2000, tg.Units.MM)
    replies = (bytes([tg.ACK]) + tg.reply(0xA0, b"\x00") + bytes([tg.ACK])
               + tg.reply(0xBA, _DEVICE_TYPE) + scan + b"\x15" + scan[:40] + scan)
    requests = tg.stream_all_request() + tg.scan_request() + tg.status_request()
    status = tg.reply(0xB1, tg.StatusBlock("V02.10", 0x25, 0, 1, 180, 1.0, 500000, 1).encode())
    return [b"\x00\x07" + replies, b"\x01\x03" + requests, b"\x02\x00" + status,
            b"\x00\x01" + bytes.fromhex("06 02 80 03 00 A0 00 10 16 0A")]


def _seed_driver() -> list[bytes]:
    return [b"", b"\x10", b"\x01", b"\x11" + bytes(12) + b"\x00" * 4,
            bytes(12) + bytes([0, 0, 1, 2, 3, 5, 6])]


def _seed_can() -> list[bytes]:
    # phase 1 (started), then: a TPDO left (statusword 0x0627, v 100), a heartbeat right
    # (operational), an EMCY left, a gyro frame, a stop
    import struct
    tpdo = struct.pack("<Hi", 0x0627, 100)
    return [b"\x01" + bytes([0, 6]) + tpdo + b"\x04" + bytes([3, 1, 5, 2])
            + bytes([4, 8]) + bytes.fromhex("1023030000000000") + b"\x04"
            + bytes([8, 8]) + struct.pack("<fBB2x", 0.1, 1, 1) + b"\x02" + bytes([16, 0, 100]),
            b"\x00", b"\x02" + bytes([0, 6]) + tpdo + b"\x01"]


def _seed_gyro() -> list[bytes]:
    import struct
    out = b""
    for i in range(8):
        out += bytes([0, 8]) + struct.pack("<fBB2x", 0.01 * i, i, 1) + b"\x14"
    return [out, bytes([1, 7]) + bytes(7) + b"\x01", bytes([0, 8]) + struct.pack(
        "<fBB2x", float("nan"), 0, 1) + b"\x01"]


def _with_corpus(name: str, seeds: Callable[[], list[bytes]]) -> Callable[[], list[bytes]]:
    return lambda: [*seeds(), *_corpus(name)]


_TARGETS = (
    Target("script", fuzz_script, ("ScriptSyntaxError",),
           "a sequence script through load_script", lambda: _files("scripts/seq/**/*.seq"),
           cover=("labbot_core.script.parser", "labbot_core.script.syntax")),
    Target("transforms", fuzz_transforms, (),
           "a *.trsf file through load_transforms (problems are returned)",
           lambda: _files("scripts/transforms/*.trsf"),
           cover=("labbot_core.script.transforms", "labbot_core.script.parser")),
    Target("sequence", fuzz_sequence, ("InputError",), "sequence.txt through load_sequence",
           lambda: _files("scripts/sequence.txt"),
           cover=("labbot_core.script.sequence",)),
    Target("tables", fuzz_tables, ("TablesError",),
           "attributes.txt and functions.txt through load_tables", _seed_tables,
           cover=("labbot_core.statemachine.tables",)),
    Target("check", fuzz_check, (),
           "a scripts directory through check_dir and check_function (problems returned)",
           _seed_check,
           cover=("labbot_core.script", "labbot_core.statemachine.tables",
                  "labbot_core.tomlsource")),
    Target("map", fuzz_map, ("MapError",), "a lab map through load_map",
           lambda: _files("maps/*.toml"),
           cover=("labbot_core.planning.mapfile", "labbot_core.planning.labmap",
                  "labbot_core.tomlsource")),
    Target("config", fuzz_config, ("ConfigError",), "a robot configuration through load_config",
           _seed_config,
           cover=("labbot_core.config.loader", "labbot_core.config.schema",
                  "labbot_core.tomlsource")),
    Target("colours", fuzz_colours, ("VisionFileError",), "the colour file through load_colours",
           lambda: _files("scripts/vision/colours.toml"),
           cover=("labbot_core.vision.colours", "labbot_core.tomlsource")),
    Target("model", fuzz_model, ("VisionFileError",), "a device model through load_model",
           _seed_model,
           cover=("labbot_core.vision.models", "labbot_core.tomlsource")),
    Target("lms200_decoder", fuzz_lms200_decoder, ("TelegramError (block decoders only)",),
           "bytes in chunks through Decoder, decode_scan and the block decoders",
           _seed_decoder,
           cover=("labbot_core.hw.lms200.telegram",)),
    Target("lms200_driver", fuzz_lms200_driver, ("LaserError (start/status futures)",),
           "the Lms200 driver against a scanner scripted by the input", _seed_driver,
           cover=("labbot_core.hw.lms200",)),
    Target("cia402", fuzz_cia402, ("DriveSequenceError (start/stop futures)",
                                   "GyroError (gyro start)"),
           "CAN frames of every COB-ID class while the CiA 402 drives run", _seed_can,
           cover=("labbot_core.hw.cia402", "labbot_core.hw.can_gyro",
                  "labbot_core.hw.cantransport.sdo")),
    Target("can_gyro", fuzz_can_gyro, ("GyroError (start future)",),
           "CAN frames into the gyro driver", _seed_gyro,
           cover=("labbot_core.hw.can_gyro",)),
    Target("jsonrpc", _server("fuzz_jsonrpc"),
           ("Fault -32700 (loads)", "Fault -32600 (to_request)", "Fault -32602 (bind)"),
           "the daemon's lines through loads, to_request, bind and the answer encoders",
           _server_seeds("seed_jsonrpc"),
           cover=("labbot_core.server.jsonrpc", "labbot_core.server.methods")),
    Target("tokens", _server("fuzz_tokens"), ("InputError",),
           "the daemon's token file through TokenFile.load", _server_seeds("seed_tokens"),
           cover=("labbot_core.server.tokens",)),
    Target("server", _server("fuzz_server"),
           ("the documented error answers (never -32603); closing only by a closing error",),
           "arbitrary lines to a real RobotServer over a socket", _server_seeds("seed_server"),
           cover=("labbot_core.server",)),
)

def _strict(fn: Callable[[bytes], Any]) -> Callable[[bytes], Any]:
    """``fn`` with warnings raised as errors, as the test suite runs (``filterwarnings``)."""
    def run_strict(data: bytes) -> Any:
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            return fn(data)
    run_strict.__name__ = run_strict.__qualname__ = fn.__name__
    run_strict.__doc__ = fn.__doc__
    return run_strict


#: every fuzz target by name; seeds include the target's regression corpus
TARGETS: dict[str, Target] = {
    t.name: Target(t.name, _strict(t.run), t.allowed, t.doc, _with_corpus(t.name, t.seeds),
                   t.cover)
    for t in _TARGETS
}
