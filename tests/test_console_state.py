"""The console's parts without the screen: the event feed, the state's rules, the texts."""

from __future__ import annotations

import threading
import time

import pytest

from labbot_core.api.client import _QueueStream
from labbot_core.events import EventBus
from labbot_core.timing import Scheduler
from labconsole.feed import EventFeed
from labconsole.messages import FeedEnded, PoseChanged, RobotEvents
from labconsole.state import ConsoleState, describe_event
from labconsole.widgets.attributes import attributes_text
from labconsole.widgets.banners import alert_text, status_text
from labconsole.widgets.functions import why_not
from labconsole.widgets.pose import pose_text
from labconsole.widgets.samples import sample_days, samples_plot


def _ev(kind_, t=0.0, seq=0, **payload):
    return {"seq": seq, "t": t, "kind": kind_, "payload": payload}


# -- the feed --------------------------------------------------------------------
def _feed(hz=10.0):
    bus = EventBus(Scheduler())
    stream = _QueueStream(bus.queue())
    posted: list = []
    feed = EventFeed(stream, posted.append, hz=hz)
    thread = threading.Thread(target=feed.run, daemon=True)
    thread.start()
    return bus, feed, posted, thread


def test_feed_coalesces_the_pose_and_keeps_every_other_event_in_order():
    bus, feed, posted, thread = _feed(hz=10.0)
    t0 = time.monotonic()
    for k in range(1000):   # as fast as they come: far above 50 Hz
        bus.publish("pose", x=float(k), y=0.0, phi=0.0, sx=0.1, sy=0.1, sphi=0.01)
        if k % 100 == 0:
            bus.publish("script_line", line=k)
    bus.publish("pose", x=1000.0, y=0.0, phi=0.0, sx=0.1, sy=0.1, sphi=0.01)
    deadline = time.monotonic() + 5
    while time.monotonic() < deadline:
        poses = [m for m in posted if isinstance(m, PoseChanged)]
        if poses and poses[-1].pose["x"] == 1000.0:
            break
        time.sleep(0.01)
    elapsed = time.monotonic() - t0
    feed.stop()
    thread.join(5)
    poses = [m for m in posted if isinstance(m, PoseChanged)]
    lines = [e["payload"]["line"] for m in posted if isinstance(m, RobotEvents)
             for e in m.events]
    assert lines == list(range(0, 1000, 100))            # none dropped, in order
    assert poses[-1].pose["x"] == 1000.0                  # the newest pose arrives
    # at most one pose per period (10 Hz) and the first at once
    assert len(poses) <= elapsed * 10 + 2, (len(poses), elapsed)
    assert feed.poses_posted == len(poses)
    assert not [m for m in posted if isinstance(m, FeedEnded)]   # stopped, not ended


def test_feed_posts_an_event_without_waiting_for_the_pose_slot():
    bus, feed, posted, thread = _feed(hz=1.0)  # a pose slot only every second
    bus.publish("pose", x=1.0, y=0.0, phi=0.0, sx=0.1, sy=0.1, sphi=0.01)
    time.sleep(0.05)
    bus.publish("pose", x=2.0, y=0.0, phi=0.0, sx=0.1, sy=0.1, sphi=0.01)
    t = time.monotonic()
    bus.publish("script_paused", file="x.seq", line=3, reason="pause")
    while not any(isinstance(m, RobotEvents) for m in posted):
        assert time.monotonic() - t < 0.5, "the event waited for the pose's slot"
        time.sleep(0.002)
    feed.stop()
    thread.join(5)
    assert next(m.pose["x"] for m in posted if isinstance(m, PoseChanged)) == 1.0


def test_replaceable_messages_replace_only_their_own_kind():
    a, b = PoseChanged({"x": 1}, 0.0), PoseChanged({"x": 2}, 0.1)
    assert a.can_replace(b)
    assert not a.can_replace(RobotEvents([]))
    assert not RobotEvents([]).can_replace(RobotEvents([]))


def test_feed_rejects_a_rate_of_zero():
    bus = EventBus(Scheduler())
    with pytest.raises(ValueError, match="hz must be positive"):
        EventFeed(_QueueStream(bus.queue()), print, hz=0)


# -- the state's rules ------------------------------------------------------------
def test_obstacle_stop_offers_resumption_only_once_the_field_is_clear():
    s = ConsoleState()
    s.apply_events([_ev("obstacle_stop", 1.0, x=3.2, y=4.1, reason="object in the field",
                        resume="acknowledge")])
    assert s.alert is not None and s.alert.where == "(3.20, 4.10) m"
    assert not s.can_acknowledge()
    changed = s.apply_events([_ev("field_clear", 2.0)])
    assert "alert" in changed and s.can_acknowledge()
    s.apply_events([_ev("acknowledged", 3.0, by="anna")])
    assert s.alert is None
    assert [e.tag for e in s.log] == ["STOP", "CLEAR", "ACK"]
    assert s.log[-1].text == "obstacle stop acknowledged by anna"


def test_auto_resume_stop_never_offers_the_key():
    s = ConsoleState()
    s.apply_events([_ev("obstacle_stop", 1.0, x=1, y=1, resume="auto"), _ev("field_clear", 2)])
    assert not s.can_acknowledge()
    assert "resumes by itself" in alert_text(s.alert).plain


def test_a_status_read_older_than_the_events_does_not_bring_a_stop_back():
    s = ConsoleState()
    s.apply_events([_ev("obstacle_stop", 10.0, x=1, y=1), _ev("acknowledged", 11.0, by="op")])
    stale = {"time": 10.5, "motion": {"state": "waiting_for_clearance", "field_occupied": False,
                                      "intrusion": [1, 1]}}
    s.apply_status(stale)
    assert s.alert is None
    fresh = dict(stale, time=12.0)
    s.apply_status(fresh)            # a fresh read is believed: the robot is waiting again
    assert s.alert is not None and s.alert.field_clear


def test_attributes_mark_the_last_change_and_unknown():
    s = ConsoleState()
    s.apply_events([_ev("attributes", 1, values={"holding": "charger", "gripper": "empty"})])
    assert s.last_changed == set()
    s.apply_events([_ev("attributes", 2, values={"holding": "false", "gripper": "empty"},
                        cause="UnparkCharger done")])
    assert s.last_changed == {"holding"}
    s.apply_events([_ev("attributes", 3, values={"holding": "false", "gripper": "unknown"},
                        cause="PickCedexCedex failed: aborted")])
    assert s.unknown == ["gripper"] and s.last_changed == {"gripper"}
    text = attributes_text(s.attributes, s.last_changed).plain
    assert "gripper unknown ?" in text and "holding false\n" in text + "\n"
    assert s.log[-1].tag == "ATTR" and s.log[-1].severity == "warning"


def test_script_position_follows_lines_pauses_and_the_end():
    s = ConsoleState()
    s.apply_events([_ev("script_line", 1, file="/r/scripts/seq/functions/ParkCharger.seq",
                        line=2, text="mobile move charger", script="ParkCharger",
                        function="ParkCharger", depth=0)])
    assert (s.script.script, s.script.line, s.script.state) == ("ParkCharger", 2, "running")
    s.apply_events([_ev("script_paused", 2, file="/r/scripts/seq/functions/ParkCharger.seq",
                        line=4, text="mobile forward 20mm", reason="breakpoint")])
    assert (s.script.line, s.script.state, s.script.reason) == (4, "paused", "breakpoint")
    s.apply_events([_ev("script_resumed", 3), _ev("script_done", 4, name="ParkCharger",
                                                  duration=3.0, lines=4)])
    assert s.script.state == "done" and s.script.line is None
    assert [e.tag for e in s.log] == ["PAUSE", "DONE"]


def test_job_events_and_what_they_ask_to_read_again():
    s = ConsoleState()
    s.apply_events([{"seq": 1, "t": 1, "kind": "job", "payload": {
        "id": "job-1", "state": "queued", "kind": "sequence", "name": "sequence", "who": "pcs"}}])
    assert s.busy and s.job["kind"] == "sequence"
    s.apply_events([_ev("job_progress", 2, id="job-1", step=3, steps=27, current="X")])
    assert "sequence queued 3/27 X" in status_text(s, "r").plain
    changed = s.apply_events([_ev("job", 3, id="job-1", state="failed", error="boom")])
    assert {"functions", "samples"} <= changed and not s.busy
    assert s.log[-1].text == "job job-1 failed: boom" and s.log[-1].severity == "error"


@pytest.mark.parametrize(("kind", "payload", "tag"), [
    ("move_failed", {"kind": "mobile move", "target": "cedex", "outcome": "failed",
                     "reason": "drive lost"}, "STOP"),
    ("drive_lost", {"reason": "left drive: no TPDO"}, "ERROR"),
    ("script_error", {"file": "/x/PickCedexCedex.seq", "line": 6, "text": "confirmmodel",
                      "cause": "no model"}, "ERROR"),
    ("interrupted", {"function": "UnparkCharger", "job": "j", "unknown": ["holding"]},
     "CRASH"),
    ("localization_status", {"status": "degraded", "reason": "few reflectors"}, "LOC"),
    ("robot_halted", {"reason": "RuntimeError: x"}, "ERROR"),
])
def test_the_log_describes_stops_errors_and_crashes(kind, payload, tag):
    got = describe_event({"seq": 1, "t": 0.0, "kind": kind, "payload": payload})
    assert got is not None and got[0] == tag


def test_the_log_leaves_out_the_pose_and_the_lines():
    assert describe_event(_ev("pose", x=1)) is None
    assert describe_event(_ev("script_line", line=1)) is None
    assert describe_event(_ev("gyro_fresh")) is None


# -- texts --------------------------------------------------------------------------
def test_why_not_names_attributes_then_other_reasons():
    f = {"unmet": [{"attribute": "holding", "required": "false", "current": "charger"}],
         "reason": "no script X.seq yet"}
    assert why_not(f) == "needs holding=false (is charger); no script X.seq yet"
    assert why_not({"unmet": [], "reason": ""}) == ""


def test_pose_text_states_sigmas_and_an_unhealthy_localization_in_words():
    t = pose_text({"x": 1.23456, "y": -2.5, "phi": 3.14159265, "sx": 0.0123, "sy": 0.02,
                   "sphi": 0.01745, "reflectors": ["R01", "R07"]}, "degraded", "few seen")
    plain = t.plain
    assert "x   1.235 ±0.012 m" in plain and "y  -2.500 ±0.020 m" in plain
    assert "φ   180.0 ±1.0 °" in plain
    assert "!! DEGRADED few seen" in plain and "refl 2: R01 R07" in plain


def test_samples_plot_and_days():
    samples = [{"wall": "2026-01-01T08:00:00+00:00", "t": 0.0, "cell_density": 2.0e5,
                "viability": 98.0},
               {"wall": "2026-01-02T08:00:00+00:00", "t": 9.0, "cell_density": 6.0e5,
                "viability": 97.0},
               {"wall": "2026-01-04T08:00:00+00:00", "t": 20.0, "cell_density": 1.8e6,
                "viability": None}]
    assert sample_days(samples) == [0.0, 1.0, 3.0]
    plain = samples_plot(samples, 60, 14).plain
    assert "cell density, cells/mL" in plain and "viability, %" in plain
    assert "1.80e+06" in plain and "2.00e+05" in plain      # the density's range
    assert "98.0" in plain and "97.0" in plain and "day 3.0" in plain
    assert "no samples yet" in samples_plot([], 60, 14).plain
    same_wall = [dict(s, wall="2026-01-01T08:00:00+00:00") for s in samples]
    assert sample_days(same_wall) == pytest.approx([0.0, 9 / 86400, 20 / 86400])
