"""The remote client's byte transport: plain TCP, or TLS on memory buffers.

The client reads on one thread and writes from any, so the TLS state is an
:class:`ssl.SSLObject` on two :class:`ssl.MemoryBIO` buffers, touched only
under one lock while the socket itself is read without it: OpenSSL does not
allow one connection to be read and written from two threads at once, which
a shared :class:`ssl.SSLSocket` would do.
"""

from __future__ import annotations

import contextlib
import socket
import ssl
import threading

__all__ = ["PlainTransport", "TlsTransport", "Transport", "client_tls_context"]


def client_tls_context(cafile: str | None = None) -> ssl.SSLContext:
    """Verify the daemon's certificate (against ``cafile``, else the system's CAs)
    and that it names the host connected to."""
    ctx = ssl.create_default_context(cafile=cafile)
    ctx.minimum_version = ssl.TLSVersion.TLSv1_2
    return ctx


class Transport:
    """Bytes to and from the daemon: ``send`` from any thread, ``recv`` from one."""

    def __init__(self, sock: socket.socket) -> None:
        self.sock = sock
        self._send_lock = threading.Lock()

    def send(self, data: bytes) -> None:
        with self._send_lock:
            self.sock.sendall(data)

    def recv(self) -> bytes:
        """Some bytes; ``b""`` when the daemon closed the connection."""
        return self.sock.recv(65536)

    def shutdown(self) -> None:
        with contextlib.suppress(OSError):
            self.sock.shutdown(socket.SHUT_RDWR)

    def close(self) -> None:
        self.sock.close()


class PlainTransport(Transport):
    """TCP as it is."""


class TlsTransport(Transport):
    """TLS over ``sock`` (handshake in the constructor, with the socket's timeout)."""

    def __init__(self, sock: socket.socket, ctx: ssl.SSLContext, server_hostname: str) -> None:
        super().__init__(sock)
        self._in = ssl.MemoryBIO()
        self._out = ssl.MemoryBIO()
        self._tls = ctx.wrap_bio(self._in, self._out, server_hostname=server_hostname)
        self._lock = threading.Lock()
        self._eof = False
        while True:
            try:
                self._tls.do_handshake()
                break
            except ssl.SSLWantReadError:
                self._flush()
                data = sock.recv(65536)
                if not data:
                    raise ConnectionResetError("the daemon closed the connection during "
                                               "the TLS handshake") from None
                self._in.write(data)
        self._flush()

    def _flush(self) -> None:
        out = self._out.read()
        if out:
            self.sock.sendall(out)

    def send(self, data: bytes) -> None:
        # one lock from encryption to the socket, so records go out in their order
        with self._send_lock, self._lock:
            self._tls.write(data)
            self._flush()

    def recv(self) -> bytes:
        while True:
            with self._lock:
                chunks = []
                try:
                    while True:
                        chunk = self._tls.read(65536)
                        if not chunk:
                            self._eof = True
                            break
                        chunks.append(chunk)
                except ssl.SSLWantReadError:
                    pass
                except ssl.SSLZeroReturnError:
                    self._eof = True
                pending = self._out.pending
            if pending:
                with self._send_lock, self._lock:
                    self._flush()   # e.g. a TLS 1.3 key update answer
            if chunks:
                return b"".join(chunks)
            if self._eof:
                return b""
            data = self.sock.recv(65536)
            if not data:
                return b""
            with self._lock:
                self._in.write(data)
