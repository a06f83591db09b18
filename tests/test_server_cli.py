"""The client commands against a served robot: ``labbot call``, ``status``,
``functions``, ``confirm``, ``ack``, ``pcs`` and ``token``, through ``main()`` in this
process (the robot in real time at half speed: the calls move for real)."""

from __future__ import annotations

import json
import socket

import pytest

from labbot_core.server import TokenFile
from labconsole.cli import main
from labconsole.cli.client_cmd import parse_every
from tests.test_server_support import START, served


@pytest.fixture(scope="module")
def lab(tmp_path_factory):
    with served(tmp_path_factory.mktemp("cli"), {"sim.speed": 0.5}) as s:
        yield s


def run(capsys, *args):
    code = main(list(args))
    out, err = capsys.readouterr()
    return code, out, err


def to(lab, *args, client="operator"):
    host, port = lab.address
    return (*args, "--connect", f"{host}:{port}", "--token-file", str(lab.tmp / "tokens"),
            "--client", client)


def test_call_status_functions_and_the_pcs(lab, capsys):
    code, out, err = run(capsys, *to(lab, "call", "UnparkCharger", "--request-id", "cli-1"))
    assert code == 0, out + err
    assert "UnparkCharger.seq:2  mobile forward -250mm" in out
    assert "function UnparkCharger done in" in out.splitlines()[-1]
    # the same request id again: the same job, not a second run
    code, out2, _ = run(capsys, *to(lab, "call", "UnparkCharger", "--request-id", "cli-1",
                                    "--json"))
    job = json.loads(out2)
    assert code == 0 and job["state"] == "done" and job["request_id"] == "cli-1"
    assert job["id"] in out
    code, out, err = run(capsys, *to(lab, "call", "UnparkCharger"))
    assert code == 1
    assert "error: UnparkCharger refused: holding required charger, current false" in err
    code, out, _ = run(capsys, *to(lab, "status", "--json"))
    st = json.loads(out)
    assert code == 0 and st["attributes"]["holding"] == "false" and st["job"] is None
    code, out, _ = run(capsys, *to(lab, "functions", "--json"))
    allowed = {f["name"] for f in json.loads(out) if f["allowed"]}
    assert code == 0 and "ParkCharger" in allowed and "UnparkCharger" not in allowed
    # the process control system: two rounds, the second refused (already parked)
    code, out, err = run(capsys, *to(lab, "pcs", "--every", "1s", "--rounds", "2",
                                     "--function", "ParkCharger", "--json", client="pcs"))
    assert code == 0, err
    rounds = [json.loads(line) for line in out.splitlines()]
    assert [r["round"] for r in rounds] == [1, 2]
    assert rounds[0]["job"]["state"] == "done", rounds[0]["job"]["error"]
    assert rounds[0]["job"]["who"] == "pcs"
    assert rounds[0]["request_id"].startswith("pcs-") and rounds[0]["request_id"].endswith("-1")
    assert rounds[1]["request_id"] == rounds[0]["request_id"][:-1] + "2"
    assert rounds[1]["job"] is None and "ParkCharger refused" in rounds[1]["note"]
    assert lab.robot.attributes() == START
    assert lab.server.reservation.holder is None     # released after each round
    code, out, _ = run(capsys, *to(lab, "status"))
    assert code == 0 and "holding=charger" in out and "reservation  │ free" in out


def test_operator_commands(lab, capsys):
    code, out, err = run(capsys, *to(lab, "ack", client="anna"))
    assert code == 1 and "nothing to acknowledge: motion is idle" in err
    code, out, err = run(capsys, *to(lab, "confirm", "holding=charger", client="anna"))
    assert code == 0 and "confirmed by anna: holding=charger" in out
    code, out, err = run(capsys, *to(lab, "confirm", "holding=charger", client="pcs"))
    assert code == 1 and "only an operator may" in err
    code, out, err = run(capsys, *to(lab, "confirm", "holding", client="anna"))
    assert code == 2 and "expected ATTRIBUTE=VALUE" in err
    code, out, err = run(capsys, *to(lab, "abort", client="anna"))
    assert code == 0 and "aborted by anna" in out
    lab.settle()


def test_without_a_daemon_and_bad_options(lab, capsys, tmp_path):
    with socket.socket() as s:        # a port nobody listens on
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    code, _, err = run(capsys, "status", "--connect", f"127.0.0.1:{port}", "--token-file",
                         str(lab.tmp / "tokens"))
    assert code == 1 and f"cannot connect to the daemon at 127.0.0.1:{port}" in err
    code, _, err = run(capsys, *to(lab, "status", client="nobody"))
    assert code == 2 and "no client 'nobody' in the token file" in err
    code, _, err = run(capsys, "status", "--connect", "localhost:99999")
    assert code == 2 and "a port from 1 to 65535" in err
    code, _, err = run(capsys, *to(lab, "pcs", "--every", "soon"))
    assert code == 2 and "--every 'soon'" in err
    assert parse_every("4h") == 14400 and parse_every("90s") == 90 and parse_every("15m") == 900
    code, _, err = run(capsys, "status", "--token-file", str(tmp_path / "none"))
    assert code == 2 and "no such token file" in err


def test_call_on_an_embedded_robot(capsys):
    code, out, err = run(capsys, "call", "UnparkCharger", "--embedded")
    assert code == 0, err
    assert "function UnparkCharger done in" in out


def test_token_add_and_list(tmp_path, capsys):
    path = tmp_path / "tokens"
    code, out, _ = run(capsys, "token", "add", "anna", "--role", "operator",
                       "--token-file", str(path))
    assert code == 0
    name, role, token = out.split()
    tf = TokenFile.load(path)       # written (private) with the defaults, then anna added
    assert [c.name for c in tf.clients] == ["pcs", "operator", "anna"]
    assert (name, role) == ("anna", "operator") and tf.get("anna").token == token
    code, out, _ = run(capsys, "token", "list", "--token-file", str(path))
    assert code == 0 and token not in out
    assert [ln.split() for ln in out.splitlines()] == [["pcs", "pcs"], ["operator", "operator"],
                                                       ["anna", "operator"]]
    code, _, err = run(capsys, "token", "add", "bob", "--role", "boss", "--token-file",
                       str(path))
    assert code == 2 and "--role 'boss'" in err


def test_the_systemd_unit(tmp_path):
    """docs/labbot.service restarts after a crash, stops with SIGTERM, and is a valid unit
    (systemd-analyze verify, on a copy whose ExecStart is this checkout's labbot)."""
    import configparser
    import shutil
    import subprocess
    import sys
    from pathlib import Path

    text = (Path(__file__).parent.parent / "docs" / "labbot.service").read_text()
    unit = configparser.ConfigParser(strict=False, interpolation=None)
    unit.read_string(text)
    svc = unit["Service"]
    assert svc["Restart"] == "on-failure" and svc["KillSignal"] == "SIGTERM"
    assert svc["ExecStart"].split()[1:3] == ["serve", "--config"]
    assert unit["Install"]["WantedBy"] == "multi-user.target"
    if shutil.which("systemd-analyze") is None:
        pytest.skip("systemd-analyze is not installed: the unit's syntax is not verified")
    labbot = Path(sys.executable).parent / "labbot"
    copy = tmp_path / "labbot.service"
    copy.write_text(text.replace("/opt/labbot/.venv/bin/labbot", str(labbot))
                    .replace("User=labbot", "User=root").replace("Group=labbot", "Group=root"))
    r = subprocess.run(["systemd-analyze", "verify", str(copy)], capture_output=True,
                       text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    assert "labbot.service" not in r.stderr, r.stderr


def test_pcs_resends_its_request_after_a_lost_connection(lab, capsys):
    """The daemon's server goes away in the middle of a round and comes back on the same
    port: the pcs reconnects, sends the same request id, and follows the one job."""
    import dataclasses
    import threading
    import time

    from labbot_core.server import RobotServer
    from labconsole.cli.client_cmd import Pcs, Target
    from tests.test_server_support import wait_until

    first = lab.another_server()
    host, port = first.address
    lab.robot.set_breakpoint("UnparkCharger.seq", 2)
    second = None
    try:
        pcs = Pcs(Target(host, port, lab.token("pcs"), "pcs", False, None), 1.0,
                  "UnparkCharger", 1, 0.2, True)
        runner = threading.Thread(target=pcs.run)
        runner.start()
        wait_until(lambda: lab.robot.status()["script"]["state"] == "paused", 20.0,
                   "the round's function at its breakpoint")
        job_id = lab.robot.status()["job"]["id"]
        first.close()                        # the network goes away
        time.sleep(0.5)
        second = RobotServer(lab.robot, dataclasses.replace(first.settings, port=port),
                             lab.tokens)
        second.start()
        wait_until(lambda: any(c.client is not None for c in second.connections), 10.0,
                   "the pcs to reconnect")
        lab.robot.abort("test")
        runner.join(20.0)
        assert not runner.is_alive()
    finally:
        lab.robot.clear_breakpoint("UnparkCharger.seq", 2)
        if second is not None:
            second.close()
        first.close()
    out = capsys.readouterr().out
    report = json.loads(out.strip().splitlines()[-1])
    assert report["job"]["id"] == job_id and report["job"]["state"] == "aborted"
    assert [j.id for j in lab.robot.jobs.values() if j.request_id == report["request_id"]] \
        == [job_id]
    lab.settle()
