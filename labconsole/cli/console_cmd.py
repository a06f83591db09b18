"""``labbot console``: the operator console, on an embedded robot or on a daemon."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from labbot_core.errors import InputError
from labconsole.cli.client_cmd import CafileOpt, ClientOpt, ConnectOpt, TlsOpt, TokenFileOpt, target
from labconsole.cli.common import RobotOptions, robot_options

__all__ = ["register"]


def register(app: typer.Typer) -> None:
    @app.command("console")
    @robot_options
    def console(
        robot: RobotOptions,
        address: ConnectOpt = None,
        token_file: TokenFileOpt = None,
        who: ClientOpt = "operator",
        tls: TlsOpt = False,
        cafile: CafileOpt = None,
        db: Annotated[Path | None, typer.Option(
            "--db", metavar="FILE", dir_okay=False, help="Embedded robot: keep its durable "
            "record in FILE (default with --sim: a temporary one; otherwise the configured "
            "store path).")
            ] = None,
    ) -> None:
        """The operator console: live map, pose, attributes, script, functions, log, samples.

        With --sim the simulated lab runs in this process in real time and stops when
        the console quits; with --connect H:P the console attaches to a daemon.
        """
        from labconsole.app import ConsoleApp
        from labconsole.embedded import embedded_client, stop_embedded

        if address is not None:
            if robot.sim or robot.config_file is not None or robot.map_file is not None:
                raise InputError("--connect attaches to a daemon: --sim, --config and --map "
                                 "are the daemon's, not the console's")
            client = target(robot, address, token_file, who, tls, cafile).connect()
            name = address
        else:
            cfg = robot.config()
            store = db
            if store is None and not cfg.simulated:
                from labbot_core.store.settings import store_path
                store = store_path(cfg)
            client = embedded_client(cfg, who=who, store=store, realtime=True)
            name = f"{cfg['robot.name']}{' (sim)' if cfg.simulated else ''}"
        try:
            ConsoleApp(client, robot_name=name).run()
        finally:
            if address is None:
                stop_embedded(client)       # type: ignore[arg-type]
            else:
                client.close()
