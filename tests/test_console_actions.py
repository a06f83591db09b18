"""Pilot tests of the operator's actions on the console, against an embedded robot.

Every action goes through the keyboard as an operator would; the outcome is
checked on the robot (through its client) and on the screen.
"""

from __future__ import annotations

from tests.test_console_support import (
    choose,
    console,
    press,
    run_async,
    run_function,
    screen,
    wait_for,
)


def _row_of(app, name: str) -> int:
    table = app.query_one("#functions")
    return list(table.functions).index(name)


async def _highlight(pilot, app, name: str) -> None:
    """Show the functions tab and move its highlight onto ``name`` by keyboard."""
    await press(pilot, "1")
    table = app.query_one("#functions")
    client = app.client

    def current() -> bool:  # the table shows what the robot says now
        now = {f["name"]: f["allowed"] for f in client.functions()}
        return {n: f["allowed"] for n, f in table.functions.items()} == now

    await wait_for(pilot, current, "the functions table up to date")
    while table.cursor_row != _row_of(app, name):
        row = table.cursor_row
        await press(pilot, "down" if row < _row_of(app, name) else "up")
        await wait_for(pilot, lambda r=row: table.cursor_row != r, "the cursor to move")
    assert table.selected() == name


@run_async
async def test_trigger_a_function_from_the_functions_tab():
    async with console() as (pilot, app, client):
        table = app.query_one("#functions")
        # the only function allowed on the charger comes first, highlighted
        assert table.selected() == "UnparkCharger"
        await wait_for(pilot, lambda: "UnparkCharger" in screen(app), "the table drawn")
        assert screen(app).split("UnparkCharger")[0].splitlines()[-1].split() == ["ok"]
        await press(pilot, "enter")
        await wait_for(pilot, lambda: app.state.job and app.state.job.get("state") == "done",
                       "the job to end")
        assert client.attributes()["holding"] == "false"
        assert app.state.attributes["holding"] == "false"
        # the change is marked, the log says the job ended, the script tab followed the run
        await wait_for(pilot, lambda: "holding          false ◀" in screen(app),
                       "the attribute change marked")
        log = [e.text for e in app.state.log]
        assert any("UnparkCharger requested by operator" in t for t in log), log
        assert any(t.startswith("job ") and t.endswith(" done") for t in log), log
        assert app.query_one("#tabs").active == "tab-script"
        assert "SCRIPT UnparkCharger" in screen(app)
        # the functions table was read again: ParkCharger and the picks are allowed now
        await wait_for(pilot, lambda: table.functions.get("ParkCharger", {}).get("allowed"),
                       "ParkCharger allowed after the unpark")


@run_async
async def test_a_refused_function_names_its_unmet_attributes():
    async with console() as (pilot, app, client):
        await _highlight(pilot, app, "PickCedexCedex")
        # before asking: the table says why not
        assert "needs holding=false (is charger)" in screen(app)
        await press(pilot, "enter")
        await wait_for(pilot, lambda: any(e.tag == "REFUSED" for e in app.state.log),
                       "the refusal in the log")
        refusal = next(e for e in app.state.log if e.tag == "REFUSED")
        assert refusal.text == "run PickCedexCedex: needs holding=false (is charger)"
        await press(pilot, "3")
        await wait_for(pilot, lambda: "REFUSED run PickCedexCedex: needs holding=false "
                       "(is charger)" in screen(app), "the refusal on the Log tab")
        # nothing ran: no job, attributes untouched
        status = client.status()
        assert status["job"] is None
        assert status["attributes"]["holding"] == "charger"


@run_async
async def test_run_the_whole_sequence_then_abort_it():
    async with console() as (pilot, app, client):
        await press(pilot, "S")
        await wait_for(pilot, lambda: app.state.job and app.state.job.get("kind") == "sequence"
                       and app.state.job.get("state") == "running", "the sequence running")
        await wait_for(pilot, lambda: "sequence running" in screen(app).splitlines()[0],
                       "the sequence on the status line")
        # let it get to the second function (past the unpark), then abort
        await wait_for(pilot, lambda: app.state.script.function == "PickCedexCedex",
                       "PickCedexCedex running")
        await press(pilot, "x")
        await wait_for(pilot, lambda: app.state.job.get("state") == "aborted",
                       "the job aborted")
        assert client.status()["job"] is None
        assert any(e.tag == "ABORT" for e in app.state.log)
        assert client.attributes()["holding"] == "false"


def _person_on_the_way(client, station: str, along: float):
    """A person standing on the path from the robot to ``station``, ``along`` metres in."""
    from labbot_core.sim.people import Person
    from tests.test_console_support import point_along

    robot = client.robot
    pose = client.status()["pose"]
    st = robot.map.station(station)
    path = robot.platform.planner.plan((pose["x"], pose["y"]), (st.x, st.y)).points
    x, y = point_along([tuple(p) for p in path], along)
    person = Person(((x, y),), 0.0, t_enter=0.0, t_leave=1e9, name="visitor")
    robot.platform.sim.crowd.add(person)
    return person, (x, y)


@run_async
async def test_obstacle_stop_alert_then_acknowledgement_once_the_field_is_clear():
    async with console() as (pilot, app, client):
        run_function(client, "UnparkCharger")
        person, (px, py) = _person_on_the_way(client, "cedex", 1.6)
        await _highlight(pilot, app, "PickCedexCedex")
        await press(pilot, "enter")
        await wait_for(pilot, lambda: app.state.alert is not None, "the obstacle alert")
        await wait_for(pilot, lambda: client.status()["motion"]["state"]
                       == "waiting_for_clearance", "the robot stopped and waiting")
        # the robot reports the field clearing (field_clear) but not its filling again while
        # it waits: the console reads that from its status, so wait for it to settle
        await wait_for(pilot, lambda: "!! OBSTACLE STOP !!" in screen(app)
                       and "Field OCCUPIED" in screen(app), "the banner, field occupied")
        text = screen(app)
        assert "press" not in text.split("Field OCCUPIED")[1][:80]
        # where: the X on the map, at the intrusion, which is the person's near side
        alert = app.state.alert
        assert ((alert.x - px) ** 2 + (alert.y - py) ** 2) ** 0.5 < 0.5, (alert, px, py)
        assert app.w_map.alert == (alert.x, alert.y)
        assert "X" in app.w_map.frame_text().split("\n", 1)[1]
        # resumption is not offered while the field is occupied: the key does nothing
        assert app.check_action("acknowledge", ()) is None
        await press(pilot, "a")
        await pilot.pause(0.3)
        assert client.status()["motion"]["state"] == "waiting_for_clearance"
        assert not any(e.tag == "ACK" for e in app.state.log)
        # the person leaves: the field clears, and only now may the operator resume
        client.robot.clock.call_soon(client.robot.platform.sim.crowd.people.remove, person)
        await wait_for(pilot, lambda: app.state.alert is not None and app.state.alert.field_clear,
                       "the field clear")
        await wait_for(pilot, lambda: "Field CLEAR" in screen(app), "the banner saying clear")
        assert app.check_action("acknowledge", ()) is True
        await press(pilot, "a")
        await wait_for(pilot, lambda: app.state.alert is None, "the alert gone")
        await wait_for(pilot, lambda: any(e.tag == "ACK" for e in app.state.log),
                       "the acknowledgement in the log")
        ack = next(e for e in app.state.log if e.tag == "ACK")
        assert ack.text == "obstacle stop acknowledged by operator"
        assert "!! OBSTACLE STOP !!" not in screen(app)
        assert client.status()["motion"]["state"] != "waiting_for_clearance"
        # the record says who acknowledged
        actions = [(e.client, e.cause) for e in client.robot.store.audit() if e.kind == "action"]
        assert ("operator", "acknowledged an obstacle stop") in actions, actions
        await press(pilot, "x")
        await wait_for(pilot, lambda: app.state.job.get("state") == "aborted", "the abort")


@run_async
async def test_breakpoint_run_to_it_then_step_and_continue():
    async with console() as (pilot, app, client):
        run_function(client, "UnparkCharger")
        await _highlight(pilot, app, "ParkCharger")
        await press(pilot, "v")
        view = app.w_script
        await wait_for(pilot, lambda: view.script == "ParkCharger", "ParkCharger's script shown")
        assert app.w_tabs.active == "tab-script" and view.has_focus
        assert view.cursor == 2            # the first command, past the comment
        await press(pilot, "down", "down")
        await wait_for(pilot, lambda: view.cursor == 4, "the cursor on line 4")
        await press(pilot, "b")
        interp = client.robot.interpreter
        await wait_for(pilot, lambda: ("ParkCharger", 4) in interp.breakpoints,
                       "the breakpoint set on the robot")
        await wait_for(pilot, lambda: "›●    4 mobile forward 20mm" in screen(app),
                       "the breakpoint mark")
        # run the function: it stops before line 4
        await press(pilot, "1")
        await _highlight(pilot, app, "ParkCharger")
        await press(pilot, "enter")
        sp = app.state.script
        await wait_for(pilot, lambda: sp.state == "paused" and sp.line == 4, "paused at line 4")
        assert sp.reason == "breakpoint"
        assert client.status()["script"]["line"] == 4
        await wait_for(pilot, lambda: "paused (breakpoint) before line 4" in screen(app),
                       "the pause on the script tab")
        assert " ●▶   4 mobile forward 20mm" in screen(app)
        # one step: line 4 runs, it pauses before line 5
        await press(pilot, "n")
        await wait_for(pilot, lambda: sp.state == "paused" and sp.line == 5, "paused at line 5")
        assert sp.reason == "step"
        assert "▶   5 popspeed" in screen(app) or "▶   5 popspeed" in screen(app).replace("›", " ")
        # continue to the end
        await press(pilot, "c")
        await wait_for(pilot, lambda: app.state.job.get("state") == "done", "the job done")
        assert client.attributes()["holding"] == "charger"
        # and the breakpoint comes off the same way
        await press(pilot, "2")
        await wait_for(pilot, lambda: view.has_focus, "the script view focused")
        view.cursor = 4
        await press(pilot, "b")
        await wait_for(pilot, lambda: not interp.breakpoints, "the breakpoint cleared")


@run_async
async def test_pause_abort_then_state_the_unknown_attribute():
    async with console() as (pilot, app, client):
        run_function(client, "UnparkCharger")
        await _highlight(pilot, app, "PickCedexCedex")
        await press(pilot, "enter")
        sp = app.state.script
        await wait_for(pilot, lambda: sp.state == "running" and sp.line == 2, "the move running")
        await press(pilot, "p")
        # the move in progress ends first: it pauses before the next line
        await wait_for(pilot, lambda: sp.state == "paused", "the pause")
        assert (sp.reason, sp.line) == ("pause", 3)
        await press(pilot, "x")
        await wait_for(pilot, lambda: app.state.job.get("state") == "aborted", "the abort")
        assert client.attributes()["gripper"] == "unknown"
        # the console asks for the physical state at once
        from labconsole.screens import ConfirmStateScreen
        await wait_for(pilot, lambda: isinstance(app.screen, ConfirmStateScreen), "the dialog")
        dialog = app.screen
        assert dialog.unknown == ["gripper"]
        # confirming without stating is refused in the dialog
        await press(pilot, "ctrl+s")
        assert isinstance(app.screen, ConfirmStateScreen)
        assert "state every attribute first: gripper" in screen(app)
        # state it by keyboard: open the list, the first value (empty), take it
        await choose(pilot, "attr-gripper", 1)
        await wait_for(pilot, lambda: dialog.chosen() == {"gripper": "empty"}, "gripper chosen")
        await press(pilot, "ctrl+s")
        await wait_for(pilot, lambda: client.attributes()["gripper"] == "empty",
                       "the robot told")
        await wait_for(pilot, lambda: not app.state.unknown, "the console knowing it")
        assert not isinstance(app.screen, ConfirmStateScreen)
        assert "?? unknown" not in screen(app)
        # no attribute stands in the way any more (the cup the pick was after is unknown to
        # the inventory until restocked: that reason remains, and the table says it)
        funcs = app.w_functions.functions
        await wait_for(pilot, lambda: not funcs["PickCedexCedex"]["unmet"] and all(
            u["current"] != "unknown" for f in funcs.values() for u in f["unmet"]),
            "the functions read again")
        assert "restock" in funcs["PickCedexCedex"]["reason"]


_CRASH = """
import os, sys
from labbot_core.api.robot import Robot
from labbot_core.config import load_config
robot = Robot(load_config(None, sim=True), realtime=False, store_path=sys.argv[1])
robot.start()
robot.call("UnparkCharger")
robot.clock.run_for(0.5)
print(robot.machine.running, flush=True)
os._exit(9)   # no clean-up, like kill -9: the record has the function begun, never ended
"""


@run_async
async def test_crash_recovery_the_operator_states_the_physical_state(tmp_path):
    import subprocess
    import sys

    from labconsole.embedded import embedded_client
    from labconsole.screens import ConfirmStateScreen
    from tests.test_console_support import sim_config

    db = tmp_path / "labbot.db"
    crashed = subprocess.run([sys.executable, "-c", _CRASH, str(db)], capture_output=True,
                             text=True, timeout=120)
    assert crashed.returncode == 9 and crashed.stdout.strip() == "UnparkCharger", crashed
    client = embedded_client(sim_config(), realtime=False, store=db)
    assert client.status()["unknown"] == ["holding"]
    async with console(client=client) as (pilot, app, client):
        # the console asks at once: holding is unknown, and nothing that needs it may run
        await wait_for(pilot, lambda: isinstance(app.screen, ConfirmStateScreen), "the dialog")
        assert app.screen.unknown == ["holding"]
        text = screen(app)
        assert "Confirm the physical state" in text and "holding" in text
        # the robot left the charger's contacts before the crash: state holding=false
        await choose(pilot, "attr-holding", 1)          # the first value: false
        await wait_for(pilot, lambda: app.screen.chosen() == {"holding": "false"},
                       "holding chosen")
        await press(pilot, "ctrl+s")
        await wait_for(pilot, lambda: client.attributes()["holding"] == "false",
                       "the robot told")
        await wait_for(pilot, lambda: any(e.tag == "ATTR" and "confirmed holding=false"
                                          in e.text for e in app.state.log),
                       "the confirmation in the log")
        entry = next(e for e in app.state.log if e.tag == "ATTR")
        assert entry.text == "operator confirmed holding=false"
        # the record: the interrupted function, then who confirmed what
        trail = [(e.kind, e.function, e.client, e.result, e.cause)
                 for e in client.robot.store.audit()]
        assert any(k == "end" and f == "UnparkCharger" and r == "interrupted"
                   for k, f, _c, r, _ in trail), trail
        assert ("action", None, "operator", "done", "confirmed the physical state") in trail
