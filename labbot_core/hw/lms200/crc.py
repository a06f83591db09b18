"""The SICK LMS-200 telegram checksum (CRC-16 as the SICK manual defines it).

This is not a table-driven standard CRC: each step shifts the register left
(feeding back 0x8005 when bit 15 falls out) and then XORs in the current byte
*and the byte before it* (``b | prev << 8``). :func:`crc16_reference` is that
definition, bit for bit, in plain Python, and is the oracle for the fast
version. :func:`crc16` runs the same recurrence as a compiled loop (numba,
cached on disk): one step per byte, about a microsecond for a 372-byte scan
telegram, which every scan pays twice (the emulator framing it, the driver
checking it).
"""

from __future__ import annotations

import numpy as np
from numba import njit

__all__ = ["crc16", "crc16_bytes", "crc16_reference"]


def crc16_reference(data: bytes | bytearray | memoryview) -> int:
    """The SICK CRC-16, bitwise, exactly as the manual states it (slow; the oracle)."""
    crc = 0
    prev = 0
    for b in bytes(data):
        # bit 15 set: shift the other 15 bits up and feed back 0x8005; else a plain shift
        crc = ((crc & 0x7FFF) << 1) ^ 0x8005 if crc & 0x8000 else (crc << 1) & 0xFFFF
        crc ^= b | (prev << 8)
        prev = b
    return crc


@njit(cache=True)
def _crc16_loop(data: np.ndarray) -> int:
    crc = 0
    prev = 0
    for i in range(data.shape[0]):
        b = int(data[i])
        crc = ((crc & 0x7FFF) << 1) ^ 0x8005 if crc & 0x8000 else (crc << 1) & 0xFFFF
        crc ^= b | (prev << 8)
        prev = b
    return crc


_warm = False


def warm_up() -> None:
    """Compile (or load from the cache) the loop now, not on the first live telegram
    (a telegram's bytes are read-only, a bytearray's not: one compilation each)."""
    global _warm
    if _warm:
        return
    crc16(b"\x02\x80")
    crc16(bytearray(b"\x02\x80"))
    _warm = True


def crc16(data: bytes | bytearray | memoryview) -> int:
    """The SICK CRC-16 of ``data`` (fast: the same recurrence, compiled)."""
    if not len(data):
        return 0
    return int(_crc16_loop(np.frombuffer(data, dtype=np.uint8)))


def crc16_bytes(data: bytes | bytearray | memoryview) -> bytes:
    """The two CRC bytes as sent on the wire (little-endian)."""
    return crc16(data).to_bytes(2, "little")
