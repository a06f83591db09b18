"""The ``labbot`` command line (Typer). Each command group lives in its own module."""

from __future__ import annotations

import typer

from labbot_core.errors import LabBotError
from labconsole.cli import (
    check_cmd,
    client_cmd,
    config_cmd,
    console_cmd,
    drive_cmd,
    laser_cmd,
    plan_cmd,
    record_cmd,
    sequence_cmd,
    serve_cmd,
    soak_cmd,
    vision_cmd,
)
from labconsole.cli.common import report_error, write_crash_log

__all__ = ["app", "main"]

app = typer.Typer(
    name="labbot",
    help="LabBot: a mobile robot for sample management in a biotechnology lab.",
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    add_completion=False,
    context_settings={"help_option_names": ["-h", "--help"]},
)
app.add_typer(config_cmd.app, name="config")
app.add_typer(laser_cmd.app, name="laser")
app.add_typer(vision_cmd.app, name="vision")
plan_cmd.register(app)
drive_cmd.register(app)
check_cmd.register(app)
record_cmd.register(app)
sequence_cmd.register(app)
soak_cmd.register(app)
serve_cmd.register(app)
client_cmd.register(app)
console_cmd.register(app)


def main(argv: list[str] | None = None) -> int:
    """Run the command line; errors become a message and an exit code, never a traceback."""
    try:
        app(args=argv, prog_name="labbot")
    except SystemExit as exc:
        code = exc.code
        return code if isinstance(code, int) else (0 if code is None else 1)
    except KeyboardInterrupt:
        report_error("interrupted")
        return 130
    except LabBotError as exc:
        report_error(str(exc))
        return exc.exit_code
    except Exception as exc:
        log = write_crash_log(exc)
        where = f"; details in {log}" if log else ""
        report_error(f"internal error: {type(exc).__name__}: {exc}{where}")
        return 70
    return 0
