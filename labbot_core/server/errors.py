"""Error codes of the daemon's protocol, and the errors a remote client raises.

JSON-RPC 2.0 fixes the codes of malformed messages; the server's own codes
(connection, authentication, reservation) are in the range the specification
leaves to the server (-32000 to -32099); refusals of the robot are positive
application codes. The table is in ``docs/PROTOCOL.md``.

The remote client turns an error back into the exception the in-process client
raises for the same thing (a refusal is
:class:`~labbot_core.api.robot.FunctionRefused` with its unmet attributes, a
busy robot :class:`~labbot_core.api.robot.RobotBusy`, ...), so a front end
handles both alike. What only happens over a network derives from
:class:`RemoteError`::

    LabBotError
    └── RemoteError                 the server answered with an error (code, data)
        ├── ConnectionLost          no connection, or it closed (why, when known)
        ├── AuthFailed              no token, a wrong token, or not authenticated yet
        ├── NotPermitted            the client's role may not do that
        ├── Reserved                another client holds the reservation
        └── ProtocolError           the server or the client broke the protocol
"""

from __future__ import annotations

from typing import Any

from labbot_core.errors import LabBotError

__all__ = [
    "APP_BUSY",
    "APP_INPUT",
    "APP_REFUSED",
    "APP_REQUEST_REUSED",
    "APP_RESUME_REFUSED",
    "APP_ROBOT_ERROR",
    "APP_ROBOT_TIMEOUT",
    "APP_UNKNOWN_JOB",
    "AUTH_FAILED",
    "AUTH_REQUIRED",
    "CODE_NAMES",
    "IDLE_TIMEOUT",
    "INTERNAL_ERROR",
    "INVALID_PARAMS",
    "INVALID_REQUEST",
    "LINE_TOO_LONG",
    "METHOD_NOT_FOUND",
    "NOT_PERMITTED",
    "PARSE_ERROR",
    "RESERVED",
    "SHUTTING_DOWN",
    "TOO_MANY_CONNECTIONS",
    "TOO_SLOW",
    "AuthFailed",
    "ConnectionLost",
    "NotPermitted",
    "ProtocolError",
    "RemoteError",
    "Reserved",
]

# -- JSON-RPC 2.0 ------------------------------------------------------------------------
PARSE_ERROR = -32700          #: the line is not JSON
INVALID_REQUEST = -32600      #: JSON, but not a request object
METHOD_NOT_FOUND = -32601     #: no such method
INVALID_PARAMS = -32602       #: wrong parameter names or types
INTERNAL_ERROR = -32603       #: a bug in the server (logged); the connection goes on

# -- the server (-32000 to -32099) -------------------------------------------------------
AUTH_REQUIRED = -32001        #: a request before ``hello``
AUTH_FAILED = -32002          #: a wrong token (the connection is closed)
NOT_PERMITTED = -32003        #: the client's role may not call the method
RESERVED = -32004             #: another client holds the reservation
LINE_TOO_LONG = -32005        #: a line over ``max_line`` bytes (skipped to the next newline)
TOO_MANY_CONNECTIONS = -32006  #: refused at connect (the connection is closed)
TOO_SLOW = -32007             #: a subscriber too far behind (the connection is closed)
IDLE_TIMEOUT = -32008         #: nothing received for too long (the connection is closed)
SHUTTING_DOWN = -32009        #: the daemon stops (the connection is closed)

# -- the robot (application errors) ------------------------------------------------------
APP_REFUSED = 1               #: a function may not run now; data: the unmet attributes
APP_BUSY = 2                  #: the robot is busy with another job
APP_UNKNOWN_JOB = 3           #: no job of that id
APP_RESUME_REFUSED = 4        #: an acknowledgement that cannot resume motion
APP_INPUT = 5                 #: a bad value in the request (data: the problems)
APP_REQUEST_REUSED = 6        #: the request id belongs to a job of an earlier run
APP_ROBOT_ERROR = 7           #: any other error the robot reports
APP_ROBOT_TIMEOUT = 8         #: the robot did not answer in time

CODE_NAMES: dict[int, str] = {
    PARSE_ERROR: "parse error", INVALID_REQUEST: "invalid request",
    METHOD_NOT_FOUND: "method not found", INVALID_PARAMS: "invalid params",
    INTERNAL_ERROR: "internal error", AUTH_REQUIRED: "authentication required",
    AUTH_FAILED: "authentication failed", NOT_PERMITTED: "not permitted",
    RESERVED: "reserved by another client", LINE_TOO_LONG: "line too long",
    TOO_MANY_CONNECTIONS: "too many connections", TOO_SLOW: "subscriber too slow",
    IDLE_TIMEOUT: "idle timeout", SHUTTING_DOWN: "shutting down",
    APP_REFUSED: "refused", APP_BUSY: "busy", APP_UNKNOWN_JOB: "unknown job",
    APP_RESUME_REFUSED: "resume refused", APP_INPUT: "bad input",
    APP_REQUEST_REUSED: "request id reused", APP_ROBOT_ERROR: "robot error",
    APP_ROBOT_TIMEOUT: "robot timeout",
}


class RemoteError(LabBotError):
    """An error response of the daemon: its ``code``, message and ``data``."""

    def __init__(self, code: int, message: str, data: Any = None) -> None:
        self.code = code
        self.data = data
        super().__init__(message)


class ConnectionLost(RemoteError):
    """There is no connection to the daemon, or it closed."""

    def __init__(self, message: str, code: int = 0, data: Any = None) -> None:
        super().__init__(code, message, data)


class AuthFailed(RemoteError):
    """The daemon did not accept the client's token (or none was given yet)."""

    exit_code = 2


class NotPermitted(RemoteError):
    """The client's role may not call that method."""


class Reserved(RemoteError):
    """Another client holds the reservation (``data``: holder, expires_in)."""


class ProtocolError(RemoteError):
    """A message that breaks the protocol (a bug on one side)."""
