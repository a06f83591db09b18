"""Snapshots of the console at 80 x 24 (usable) and 120 x 40 (comfortable).

The screen is read from Textual's SVG screenshot as text (``labconsole.screenshot``)
and checked two ways: structurally (every panel there, nothing wider than the
terminal, the marks that need no colour), and against the committed text in
``tests/snapshots/`` with the pose panel masked (its figures move with the
EKF's noise). ``LABBOT_SNAPSHOTS=update`` rewrites the committed files (and
an SVG beside each, to look at).
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest
from rich.cells import cell_len

from labbot_core.store import Sample
from labconsole.messages import RobotEvents
from labconsole.screens import ConfirmStateScreen, HelpScreen
from labconsole.screenshot import screen_lines
from tests.test_console_support import console, press, run_async, screen, wait_for

SNAPSHOTS = Path(__file__).resolve().parent / "snapshots"
MASK = "¤"


def _masked(app, lines: list[str]) -> list[str]:
    """The lines with the pose panel's region replaced by ``MASK``."""
    out = [list(line.ljust(app.size.width)) for line in lines]
    r = app.query_one("#pose").region
    for y in range(r.y, min(r.y + r.height, len(out))):
        for x in range(r.x, min(r.x + r.width, app.size.width)):
            out[y][x] = MASK
    return ["".join(row).rstrip() for row in out]


async def _steady(pilot, app) -> list[str]:
    """The masked screen once two looks a moment apart agree (widgets settle lazily)."""
    last = None
    for _ in range(50):
        lines = _masked(app, screen_lines(app))
        if lines == last:
            return lines
        last = lines
        await pilot.pause(0.2)
    raise AssertionError("the screen never settled")


async def _check_golden(pilot, app, name: str) -> None:
    lines = await _steady(pilot, app)
    path = SNAPSHOTS / f"{name}.txt"
    if os.environ.get("LABBOT_SNAPSHOTS") == "update":
        SNAPSHOTS.mkdir(exist_ok=True)
        path.write_text("\n".join(lines) + "\n", encoding="utf-8")
        (SNAPSHOTS / f"{name}.svg").write_text(app.export_screenshot(title=name),
                                               encoding="utf-8")
    want = path.read_text(encoding="utf-8").splitlines()
    diff = [f"row {k}:\n  want {w!r}\n  got  {g!r}"
            for k, (w, g) in enumerate(zip(want, lines, strict=False)) if w != g]
    assert len(want) == len(lines) and not diff, "\n".join(diff[:8])


def _settled(app) -> bool:
    text = screen(app)
    return all(w in text for w in ("UnparkCharger", "refl ", "q Quit"))


def _check_structure(app, width: int, height: int) -> list[str]:
    lines = screen_lines(app)
    assert len(lines) == height, "\n".join(lines)
    assert all(cell_len(line) <= width for line in lines)
    top = lines[0]
    assert top.startswith(" labbot-1 (sim) ")
    for word in ("JOB no job", "MOVE idle", "SCRIPT idle", "LOC ok"):
        assert word in top
    text = "\n".join(lines)
    assert "MAP ellipse 95%×10" in lines[1]
    for word in ("POSE EKF ±1σ", "ATTRIBUTES", "holding", "charger", "gripper", "fridge",
                 "centrifugeloaded", "tubeempty", "barcode", "loc OK", "refl "):
        assert word in text, word
    # the robot on the charger (station 1, under it) faces west; stations 2-9 are on the map
    map_rows = lines[2:2 + app.query_one("#map").size.height - 1]
    map_text = "\n".join(row[:app.query_one("#map").size.width] for row in map_rows)
    assert "←" in map_text
    assert all(str(k) in map_text for k in range(2, 10))
    tabs = next(k for k, line in enumerate(lines) if "1 Functions" in line)
    assert lines[tabs].split() == ["1", "Functions", "2", "Script", "3", "Log", "4", "Samples"]
    assert lines[tabs + 2].split()[:3] == ["now", "function", "why"]
    assert lines[tabs + 3].split()[:2] == ["ok", "UnparkCharger"]
    footer = lines[-1]
    for key in ("? Help", "S Sequence", "p Pause", "c Cont.", "n Step", "x Abort", "q Quit"):
        assert key in footer, (key, footer)
    assert "Acknowledge" not in footer        # no stop: nothing to acknowledge
    return lines


@pytest.mark.parametrize("size", [(80, 24), (120, 40)])
@run_async
async def test_the_console_at_rest(size):
    width, height = size
    async with console(size=size) as (pilot, app, _client):
        await wait_for(pilot, lambda: _settled(app), "the screen drawn")
        lines = _check_structure(app, width, height)
        wide = width >= 110
        assert app.screen.has_class("-wide") == wide
        legend = "stations: 1=charger" in "\n".join(lines)
        assert legend == wide             # the map's key beside it only when there is room
        await _check_golden(pilot, app, f"console-{width}x{height}")


def _stop_event(x: float, y: float) -> dict:
    # the payload the motion controller publishes (labbot_core.motion.controller)
    return {"seq": 10**6, "t": 1e6, "kind": "obstacle_stop",
            "payload": {"reason": "object in the protective field", "x": x, "y": y,
                        "speed": 0.3, "stopping_distance": 0.2, "resume": "acknowledge"}}


@pytest.mark.parametrize("size", [(80, 24), (120, 40)])
@run_async
async def test_the_obstacle_alert_fits_and_needs_no_colour(size):
    width, height = size
    async with console(size=size) as (pilot, app, _client):
        await wait_for(pilot, lambda: _settled(app), "the screen drawn")
        app.post_message(RobotEvents([_stop_event(4.0, 5.5)]))
        await wait_for(pilot, lambda: "!! OBSTACLE STOP !!" in screen(app) and "a Ack"
                       in screen_lines(app)[-1], "the banner, and the key in the footer")
        lines = screen_lines(app)
        assert len(lines) == height and all(cell_len(x) <= width for x in lines)
        text = "\n".join(lines)
        assert "at (4.00, 5.50) m (X on the map)" in text
        assert "Field OCCUPIED" in text
        assert "X" in app.w_map.frame_text().split("\n", 1)[1]
        assert "MOVE obstacle stop" in lines[0]
        assert "a Ack" in lines[-1]                # shown, but not offered yet (disabled)
        assert app.check_action("acknowledge", ()) is None


@run_async
async def test_help_and_the_state_dialog_fit_at_80x24():
    async with console(size=(80, 24)) as (pilot, app, _client):
        await press(pilot, "question_mark")
        await wait_for(pilot, lambda: isinstance(app.screen, HelpScreen)
                       and "LabBot operator console: keys" in screen(app), "the help")
        assert "acknowledge" in screen(app)
        assert all(cell_len(x) <= 80 for x in screen_lines(app))
        await press(pilot, "escape")
        await wait_for(pilot, lambda: not isinstance(app.screen, HelpScreen), "help closed")
        # two unknown attributes (as after a failed function): both asked for, and it fits
        values = dict(app.state.attributes, gripper="unknown", holding="unknown")
        app.post_message(RobotEvents([{"seq": 10**6, "t": 1e6, "kind": "attributes",
                                       "payload": {"values": values, "running": None,
                                                   "cause": "X failed: aborted"}}]))
        await wait_for(pilot, lambda: isinstance(app.screen, ConfirmStateScreen)
                       and "Confirm (ctrl+s)" in screen(app), "the dialog")
        lines = screen_lines(app)
        text = "\n".join(lines)
        assert "Confirm the physical state" in text
        assert "gripper" in text and "holding" in text and "Confirm (ctrl+s)" in text
        assert "Later (escape)" in text
        assert all(cell_len(x) <= 80 for x in lines)
        await press(pilot, "escape")        # later: the line at the top stays
        await wait_for(pilot, lambda: not isinstance(app.screen, ConfirmStateScreen),
                       "the dialog put off")
        assert "?? unknown: gripper, holding · press u" in screen(app)


@pytest.mark.parametrize("size", [(80, 24), (120, 40)])
@run_async
async def test_samples_table_and_plot(size):
    async with console(size=size) as (pilot, app, client):
        await press(pilot, "4")
        await wait_for(pilot, lambda: "no samples yet" in screen(app), "the empty plot")
        # a cultivation's results, recorded as the sequence's last function records them
        store = client.robot.store
        attrs = client.attributes()
        days = [0, 1, 2, 3, 4]
        density = [2.1e5, 4.0e5, 8.2e5, 1.6e6, 2.9e6]
        viability = [98.5, 98.1, 97.4, 96.0, 93.2]
        for k, d in enumerate(days):
            entry = store.begin_function(f"job-{k}", "PlaceCedexCedex", "pcs", None, attrs)
            store.commit_function(entry, "done", attrs, samples=[Sample(
                f"B{k:04d}", "run-7", density[k], viability[k], t=d * 86400.0)])
        await press(pilot, "r")
        await wait_for(pilot, lambda: len(app.w_samples.samples) == 5, "the samples read")
        await wait_for(pilot, lambda: "B0004" in screen(app), "the table drawn")
        text = screen(app)
        assert "cell density, cells/mL" in text and "viability, %" in text
        assert "2.90e+06" in text and "2.10e+05" in text
        assert "98.5" in text and "93.2" in text and "day 4.0" in text
        table = app.query_one("#samples-table")
        assert table.row_count == 5
        row = table.get_row_at(4)
        assert row[0] == "B0004" and row[2] == "2.900e+06" and row[3] == "93.2"
        assert all(cell_len(x) <= size[0] for x in screen_lines(app))
