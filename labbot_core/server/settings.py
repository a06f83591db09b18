"""The ``[server]`` configuration: where the daemon listens, its tokens, TLS and limits."""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

from labbot_core.config import Config
from labbot_core.config.schema import Key, register

__all__ = ["DEFAULT_PORT", "DEFAULT_TOKEN_FILE", "SERVER", "ServerSettings", "resolve_path"]

#: the daemon's TCP port unless configured otherwise
DEFAULT_PORT = 7430
#: beside the durable record in the robot's state directory (XDG state home)
DEFAULT_TOKEN_FILE = "~/.local/state/labbot/tokens"

SERVER = register("server", "The robot daemon's network service (docs/PROTOCOL.md).", [
    Key("host", "127.0.0.1", "Address to listen on. Loopback by default; give the lab "
        "network's address (or 0.0.0.0) only when clients elsewhere must reach the robot."),
    Key("port", DEFAULT_PORT, "TCP port (0: any free port, printed at start).",
        min=0, max=65535),
    Key("token_file", DEFAULT_TOKEN_FILE, "File of the clients' tokens (one client a line: "
        "NAME ROLE TOKEN), generated on first start, readable only by its owner. '~' and "
        "$VARIABLES are expanded, a relative name is relative to this file; the default "
        "follows $XDG_STATE_HOME when it is set.", kind="str"),
    Key("tls_cert", "", "TLS certificate chain (PEM); with tls_key, clients must speak TLS. "
        "Empty: plain TCP.", kind="str"),
    Key("tls_key", "", "Private key (PEM) of tls_cert.", kind="str"),
    Key("max_connections", 32, "Connections served at once; more are refused with an error.",
        min=1, max=4096),
    Key("auth_timeout", 10.0, "A new connection that has not authenticated (hello) within "
        "this time is closed.", unit="s", min=0.1, max=3600.0),
    Key("idle_timeout", 60.0, "A connection that sends nothing for this long (not even a "
        "ping) is taken for half-open and closed.", unit="s", min=0.1, max=86400.0),
    Key("reservation_timeout", 30.0, "The controlling client's reservation expires when it "
        "has sent nothing for this long.", unit="s", min=0.1, max=86400.0),
    Key("max_line", 65536, "Longest request line (bytes, without the newline); longer ones "
        "are refused.", min=256, max=16 * 1024 * 1024),
    Key("pose_rate", 10.0, "Highest rate of pose events sent to a subscriber (the newest "
        "pose replaces an unsent one).", unit="Hz", min=0.1, max=1000.0),
    Key("max_backlog", 2000, "Events a subscriber may fall behind (while its socket does not "
        "take more) before it is disconnected with an error.", min=10, max=1_000_000),
    Key("write_buffer", 262144, "Bytes buffered for a connection's socket before its "
        "requests are no longer read and its events wait in the backlog.",
        min=4096, max=64 * 1024 * 1024),
    Key("max_pending", 64, "Requests of one connection waiting to be carried out before the "
        "server stops reading from it.", min=1, max=100_000),
    Key("status_max_age", 0.02, "How old the status snapshot served to readers may be; "
        "anything a client changes, and every event but pose, renews it.", unit="s",
        min=0.0, max=10.0),
    Key("workers", 4, "Threads that carry requests to the robot.", min=1, max=64),
    Key("max_rate", 0.0, "Requests a second the server answers in all (0: no limit); "
        "beyond it the server reads no faster, bounding the processor time a flood of "
        "clients takes from the robot's real-time loop (same process). Costs latency at "
        "the limit (bench/server.py).", unit="1/s", min=0.0, max=1e6),
])


def resolve_path(cfg: Config, raw: str, default: str | None = None) -> Path:
    """A file name of the configuration, resolved now (``~``, variables, relative).

    ``default`` is the registered default under ``~/.local/state``: when the
    value is that default and ``$XDG_STATE_HOME`` is set, the file is there.
    """
    state = os.environ.get("XDG_STATE_HOME")
    if default is not None and raw == default and state:
        return Path(state) / "labbot" / Path(raw).name
    path = Path(os.path.expandvars(os.path.expanduser(raw)))
    if not path.is_absolute() and cfg.file is not None:
        path = Path(cfg.file).resolve().parent / path
    return path


@dataclass(frozen=True)
class ServerSettings:
    """The ``[server]`` section as the server uses it (seconds, bytes)."""

    host: str = "127.0.0.1"
    port: int = DEFAULT_PORT
    token_file: Path = Path(os.path.expanduser(DEFAULT_TOKEN_FILE))
    tls_cert: Path | None = None
    tls_key: Path | None = None
    max_connections: int = 32
    auth_timeout: float = 10.0
    idle_timeout: float = 60.0
    reservation_timeout: float = 30.0
    max_line: int = 65536
    pose_rate: float = 10.0
    max_backlog: int = 2000
    write_buffer: int = 262144
    max_pending: int = 64
    status_max_age: float = 0.02
    workers: int = 4
    max_rate: float = 0.0

    @property
    def tls(self) -> bool:
        return self.tls_cert is not None

    @classmethod
    def from_config(cls, cfg: Config, *, host: str | None = None,
                    port: int | None = None) -> ServerSettings:
        """The settings of ``cfg``; ``host``/``port`` override it (command-line options)."""
        s = cfg.section("server")
        cert = resolve_path(cfg, s["tls_cert"]) if s["tls_cert"] else None
        key = resolve_path(cfg, s["tls_key"]) if s["tls_key"] else None
        return cls(
            host=host if host is not None else s["host"],
            port=port if port is not None else s["port"],
            token_file=resolve_path(cfg, s["token_file"], DEFAULT_TOKEN_FILE),
            tls_cert=cert, tls_key=key if key is not None else cert,
            max_connections=s["max_connections"], auth_timeout=s["auth_timeout"],
            idle_timeout=s["idle_timeout"], reservation_timeout=s["reservation_timeout"],
            max_line=s["max_line"], pose_rate=s["pose_rate"], max_backlog=s["max_backlog"],
            write_buffer=s["write_buffer"], max_pending=s["max_pending"],
            status_max_age=s["status_max_age"], workers=s["workers"], max_rate=s["max_rate"])
