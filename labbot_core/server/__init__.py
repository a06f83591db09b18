"""The robot daemon's network service and its remote client (docs/PROTOCOL.md).

:class:`RobotServer` serves a :class:`~labbot_core.api.robot.Robot` over
JSON-RPC 2.0 on TCP (one JSON text a line, optional TLS) to the named
clients of a :class:`TokenFile`; :class:`RemoteClient` is the
:class:`~labbot_core.api.client.RobotClient` on such a daemon.
"""

from labbot_core.server.client import RemoteClient, parse_address
from labbot_core.server.errors import (
    AuthFailed,
    ConnectionLost,
    NotPermitted,
    ProtocolError,
    RemoteError,
    Reserved,
)
from labbot_core.server.server import RobotServer, server_tls_context
from labbot_core.server.settings import ServerSettings
from labbot_core.server.tokens import ROLES, ClientToken, TokenFile

__all__ = [
    "ROLES",
    "AuthFailed",
    "ClientToken",
    "ConnectionLost",
    "NotPermitted",
    "ProtocolError",
    "RemoteClient",
    "RemoteError",
    "Reserved",
    "RobotServer",
    "ServerSettings",
    "TokenFile",
    "parse_address",
    "server_tls_context",
]
