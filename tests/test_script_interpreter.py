"""The interpreter on the simulated operations: runs, control, runtime errors, re-reading."""

import math
import shutil

import numpy as np
import pytest

from labbot_core.errors import InputError
from labbot_core.events import EventBus
from labbot_core.hw.arm import Transform
from labbot_core.script.interpreter import (
    Interpreter,
    RunState,
    ScriptAborted,
    ScriptBusy,
    ScriptRuntimeError,
)
from labbot_core.script.library import scan
from labbot_core.sim.force import Contact
from labbot_core.sim.operations import build_sim_operations
from labbot_core.statemachine import MemoryStateStore, StateMachine, StateRefused, load_tables
from labbot_core.timing import Scheduler
from tests.conftest import ROOT

TEST_TRSF = """\
A      0.50  0.00  0.30   180 0 0
B      0.60  0.00  0.30   180 0 0
FAR    2.00  0.00  0.30   180 0 0
SMALL  0     0     2mm
BIG    0     0     5mm
"""


class Lab:
    def __init__(self, root):
        self.root = root
        self.scheduler = Scheduler()
        self.bus = EventBus(self.scheduler)
        self.events = []
        self.bus.subscribe(self.events.append)
        self.sim = build_sim_operations(self.scheduler, events=self.bus, seed=7)
        self.store = MemoryStateStore()
        self.machine = StateMachine(load_tables(root), store=self.store, events=self.bus,
                                    clock=self.scheduler)
        self.interp = Interpreter(self.scheduler, self.sim.ops, root=root, events=self.bus,
                                  machine=self.machine)

    def script(self, name, text):
        (self.root / "seq" / "test").mkdir(exist_ok=True)
        (self.root / "seq" / "test" / f"{name}.seq").write_text(text)
        return self.root / "seq" / "test" / f"{name}.seq"

    def run(self, task):
        return self.scheduler.run_until_complete(task, timeout=3600)

    def kinds(self, kind):
        return [e for e in self.events if e.kind == kind]

    def transform(self, name):
        lib, _ = scan(self.root)
        return lib.transforms[name].value

    def contact_below(self, trsf_name, depth, stiffness):
        """A surface ``depth`` above the z of transform ``trsf_name``'s origin."""
        p = self.transform(trsf_name).position + np.array([0.0, 0.0, depth])
        self.sim.force.contacts.append(Contact("surface", tuple(p), (0, 0, 1), stiffness, 0.1))


@pytest.fixture
def lab(tmp_path):
    root = tmp_path / "scripts"
    shutil.copytree(ROOT / "scripts", root, ignore=shutil.ignore_patterns("vision"))
    (root / "transforms" / "test.trsf").write_text(TEST_TRSF)
    return Lab(root)


def test_a_function_runs_with_an_event_for_every_line(lab):
    r = lab.run(lab.interp.invoke("UnparkCharger"))
    assert r.ended - r.started == pytest.approx(0.25 / 0.35)  # 250 mm at the mean speed
    lab.events.clear()
    r = lab.run(lab.interp.invoke("PickTubeStorage"))
    lines = lab.kinds("script_line")
    assert r.lines == len(lines)
    assert lines[0].payload["text"] == "mobile move storage"
    assert lines[0].payload["depth"] == 0 and lines[0].payload["function"] == "PickTubeStorage"
    sub = [e for e in lines if e.payload["script"] == "LookAtStorage"]
    assert sub and all(e.payload["depth"] == 1 for e in sub)
    for e in lines:  # every event is a JSON value the console can show
        assert e.to_json()
        assert set(e.payload) >= {"file", "line", "text", "depth"}
    assert lab.machine.state["gripper"] == "nunc"
    assert lab.machine.state["barcode"] == "false"
    assert lab.kinds("script_done")[-1].payload["name"] == "PickTubeStorage"
    arm = lab.sim.arm
    assert arm.braked and arm.pose().close_to(arm.park_pose, 1e-9, 1e-9)
    assert lab.sim.platform.at == "storage"
    assert [c for _t, c, _g in lab.sim.gripper.record] == ["open", "close"]
    # the grasp went to the slot selectslot chose, displaced by what vision found
    t_close = next(t for t, c, _g in lab.sim.gripper.record if c == "close")
    grasp = [tgt for t, cmd, tgt, _s in arm.record if cmd == "move" and t < t_close][-1]
    storage, slot, nunc = (lab.transform(n) for n in ("STORAGE", "SLOT", "NUNC_GRASP"))
    truth = lab.sim.platform.docking_error @ storage @ slot @ nunc
    assert np.linalg.norm(grasp.position - truth.position) < 0.0015


def test_the_speed_stack_scales_motions_and_is_popped_when_a_script_returns(lab):
    lab.script("Speeds", "arm start\nmovej A\nmove B\npushspeed 0.5\nmove A\npushspeed 0.5\n"
               "move B\ncall Faster\nmove A\npopspeed\nmove B\n")
    lab.script("Faster", "pushspeed 4\nmove A\nmove B\n")
    lab.run(lab.interp.run("Speeds"))
    rec = [(t, s) for t, cmd, _tgt, s in lab.sim.arm.record if cmd == "move"]
    assert [s for _t, s in rec] == [1.0, 0.5, 0.25, 1.0, 1.0, 0.25, 0.5]
    # 100 mm at 0.1 m/s times the factor; Faster's push is gone after it returns
    durations = np.diff([t for t, _s in rec] + [lab.scheduler.now()])
    np.testing.assert_allclose(durations, [1.0, 2.0, 4.0, 1.0, 1.0, 4.0, 2.0], atol=0.011)


def test_step_runs_one_line_at_a_time_into_sub_scripts(lab):
    lab.script("Outer", "arm start\ncall Inner\nmovej A\n")
    lab.script("Inner", "movej B\nmovej A\n")
    lab.interp.add_breakpoint("Outer", 1)
    task = lab.interp.run("Outer")
    lab.scheduler.run_for(10)
    assert lab.interp.state is RunState.PAUSED
    assert lab.kinds("script_paused")[-1].payload["reason"] == "breakpoint"
    seen = []
    for _ in range(5):
        assert lab.interp.state is RunState.PAUSED
        lab.interp.step()
        lab.scheduler.run_for(30)
        seen.append([(e.payload["script"], e.payload["line"]) for e in lab.kinds("script_line")])
    assert [s[-1] for s in seen] == [("Outer", 1), ("Outer", 2), ("Inner", 1), ("Inner", 2),
                                     ("Outer", 3)]
    assert [len(s) for s in seen] == [1, 2, 3, 4, 5]  # exactly one line per step
    assert task.done() and lab.interp.state is RunState.DONE


def test_pause_lets_the_motion_end_then_holds_before_the_next_line(lab):
    lab.script("Long", "arm start\nmovej A\nmove FAR * I\n")  # FAR is refused later
    lab.script("Two", "arm start\nmovej A\nmove B\nmove A\n")
    task = lab.interp.run("Two")
    lab.scheduler.run_until(lab.scheduler.now() + 0.4 + 0.5)  # brakes off, half-way to A
    assert lab.sim.arm.moving
    lab.interp.pause()
    lab.scheduler.run_for(120)
    assert lab.interp.state is RunState.PAUSED
    assert not lab.sim.arm.moving
    paused = lab.kinds("script_paused")[-1].payload
    assert (paused["line"], paused["reason"], paused["text"]) == (3, "pause", "move B")
    assert lab.sim.arm.pose().close_to(lab.transform("A"), 1e-9, 1e-9)  # the move ended
    assert [e.payload["line"] for e in lab.kinds("script_line")] == [1, 2]
    lab.interp.resume()
    lab.run(task)
    assert [e.payload["line"] for e in lab.kinds("script_line")] == [1, 2, 3, 4]


def test_a_breakpoint_pauses_before_its_line_in_a_sub_script(lab):
    path = lab.root / "seq" / "sub" / "LookAtStorage.seq"
    lab.interp.add_breakpoint(path, 3)
    lab.run(lab.interp.invoke("UnparkCharger"))
    task = lab.interp.invoke("PickTubeStorage")
    lab.scheduler.run_for(600)
    assert lab.interp.state is RunState.PAUSED
    assert lab.interp.position == (path, 3)
    last = lab.kinds("script_line")[-1].payload
    assert (last["script"], last["line"]) == ("LookAtStorage", 2)
    assert lab.machine.running == "PickTubeStorage"
    lab.interp.remove_breakpoint(path, 3)
    lab.interp.resume()
    lab.run(task)
    assert lab.machine.state["gripper"] == "nunc"


def test_abort_halts_the_arm_mid_motion_and_makes_the_changes_unknown(lab):
    lab.run(lab.interp.invoke("UnparkCharger"))
    task = lab.interp.invoke("PickTubeStorage")
    # run until the first arm motion is under way, then abort
    while not lab.sim.arm.moving:
        lab.scheduler.run_for(0.05)
    lab.scheduler.run_for(0.3)
    start, target = lab.sim.arm.park_pose, lab.sim.arm.record[-1][2]
    lab.interp.abort()
    with pytest.raises(ScriptAborted) as e:
        lab.run(task)
    assert "PickTubeStorage aborted at" in str(e.value)
    assert e.value.line is not None
    arm = lab.sim.arm
    assert not arm.moving
    here = arm.pose()
    lab.scheduler.run_for(60)
    assert arm.pose() == here  # it stays where it stopped
    assert 0.01 < np.linalg.norm(here.position - start.position) < np.linalg.norm(
        target.position - start.position) - 0.01
    assert lab.interp.state is RunState.ABORTED
    assert lab.machine.state["gripper"] == lab.machine.state["tubeempty"] == "unknown"
    assert lab.machine.state["holding"] == "false"
    assert lab.kinds("script_aborted")[-1].payload["unknown"] == ["barcode", "gripper",
                                                                   "tubeempty"]
    with pytest.raises(StateRefused, match="gripper required empty, current unknown"):
        lab.interp.invoke("PickCedexCedex")
    lab.machine.confirm("gripper", "empty")
    assert lab.machine.allowed("PickCedexCedex")
    # the arm was left where it stopped: moving the platform is refused until it is parked
    lab.machine.confirm("tubeempty", "true")
    lab.machine.confirm("barcode", "false")
    with pytest.raises(ScriptRuntimeError, match="the arm is not in its park position"):
        lab.run(lab.interp.invoke("PickCedexCedex"))


def test_a_model_not_confirmed_stops_the_function_naming_line_and_cause(lab):
    path = lab.root / "seq" / "functions" / "PickCedexCedex.seq"
    path.write_text(path.read_text().replace("confirmmodel cedex D", "confirmmodel fridge D"))
    lab.run(lab.interp.invoke("UnparkCharger"))
    moves_before = len(lab.sim.arm.record)
    with pytest.raises(ScriptRuntimeError) as e:
        lab.run(lab.interp.invoke("PickCedexCedex"))
    err = e.value
    assert (err.file, err.line, err.text) == (path, 6, "confirmmodel fridge D")
    assert err.cause == ("confirmmodel fridge: model 'fridge' not confirmed (the camera sees "
                         "the cedex)")
    assert str(err).startswith(f"{path}:6: confirmmodel fridge D: confirmmodel fridge")
    assert not lab.sim.arm.moving
    # arm start, approach, move to the camera view: nothing after
    assert len(lab.sim.arm.record) == moves_before + 3
    assert lab.machine.state["gripper"] == "unknown"
    ev = lab.kinds("script_error")[-1].payload
    assert (ev["line"], ev["unknown"]) == (6, ["gripper"])
    assert lab.interp.state is RunState.FAILED


def test_a_force_limit_stops_the_arm_where_it_was_hit(lab):
    lab.run(lab.interp.invoke("UnparkCharger"))
    # something 10 mm above the tube's grip height, 4000 N/m: 15 N after 3.75 mm
    lab.contact_below("STORAGE", 0.05, 4000.0)
    with pytest.raises(ScriptRuntimeError) as e:
        lab.run(lab.interp.invoke("PickTubeStorage"))
    err = e.value
    assert err.line == 10 and err.text == ("fmove ABORT f > 15 STORAGE * D * SLOT * "
                                           "NUNC_GRASP")
    assert err.cause.startswith("fmove: force limit hit (f > 15 N): measured f = ")
    surface = lab.transform("STORAGE").position[2] + 0.05
    # 25 mm/s: 0.25 mm (1 N) per control cycle, plus the sensor noise
    assert lab.sim.arm.pose().position[2] == pytest.approx(surface - 15 / 4000, abs=4e-4)
    assert not lab.sim.arm.moving
    assert [c for _t, c, _g in lab.sim.gripper.record] == ["open"]  # it never closed
    assert lab.machine.state["gripper"] == "unknown"
    assert lab.interp.state is RunState.FAILED


def test_fmove_stops_on_its_ctrl_condition(lab):
    for f in ("UnparkCharger", "PickTubeStorage"):
        lab.run(lab.interp.invoke(f))
    lab.contact_below("SAMPLER", 0.014, 4000.0)  # the seat: 4 mm above SEAT, soft
    lab.run(lab.interp.invoke("HoldTubeSampler"))
    assert lab.machine.state["holding"] == "sampler"
    w = lab.sim.force.record[-1]
    assert -12 < w.fz < -8  # stopped within a control cycle of 8 N
    seat = lab.transform("SAMPLER").position[2] + 0.014
    assert lab.sim.arm.pose().position[2] == pytest.approx(seat + w.fz / 4000.0, abs=7e-4)
    # only the take may follow
    with pytest.raises(StateRefused, match="holding required false, current sampler"):
        lab.interp.invoke("ParkCharger")
    lab.run(lab.interp.invoke("TakeTubeSampler"))
    assert lab.machine.state["holding"] == "false"
    assert lab.machine.state["tubeempty"] == "false"


def test_a_target_out_of_reach_is_refused_before_the_arm_moves(lab):
    path = lab.script("Reach", "arm start\nmovej A\nmove FAR\n")
    with pytest.raises(ScriptRuntimeError) as e:
        lab.run(lab.interp.run("Reach"))
    assert (e.value.file, e.value.line) == (path, 3)
    # the PA-10's reach for the tool point: wrist centre 0.342 (E1 folded to its
    # 137 deg) to 0.930 m from the shoulder, +-0.270 m wrist and tool
    assert e.value.cause == ("move: target (2000.0, 0.0, 300.0) mm is 2.000 m from the "
                             "shoulder; the arm reaches 0.072 to 1.200 m")
    assert lab.sim.arm.pose().close_to(lab.transform("A"), 1e-9, 1e-9)
    assert [c for _t, c, _g, _s in lab.sim.arm.record] == ["start", "movej"]


def test_scripts_are_re_read_at_every_invocation(lab):
    path = lab.script("Probe", "mobile forward 70mm\n")
    r = lab.run(lab.interp.run("Probe"))
    assert r.ended - r.started == pytest.approx(0.2)
    path.write_text("mobile forward 350mm\n")
    r = lab.run(lab.interp.run("Probe"))
    assert r.ended - r.started == pytest.approx(1.0)
    with open(lab.root / "transforms" / "test.trsf", "a") as fh:
        fh.write("C 0.55 0.05 0.3 180 0 0\n")
    path.write_text("arm start\nmovej C\n")
    lab.run(lab.interp.run("Probe"))
    assert lab.sim.arm.pose().close_to(Transform.from_coords(0.55, 0.05, 0.3, math.pi),
                                       1e-9, 1e-9)


def test_a_broken_edit_refuses_the_call_before_anything_moves(lab):
    lab.run(lab.interp.invoke("UnparkCharger"))
    sub = lab.root / "seq" / "sub" / "LookAtStorage.seq"
    sub.write_text(sub.read_text() + "mvoe STORAGE\n")
    before = (len(lab.sim.arm.record), len(lab.sim.platform.record), lab.machine.state)
    with pytest.raises(InputError) as e:
        lab.interp.invoke("PickTubeStorage")
    n = len(sub.read_text().splitlines())
    assert f"{sub}:{n}:1: unknown command 'mvoe' (did you mean 'move'?)" in str(e.value)
    lab.scheduler.run_for(60)
    assert (len(lab.sim.arm.record), len(lab.sim.platform.record), lab.machine.state) == before
    assert lab.machine.running is None
    assert lab.kinds("script_refused")[-1].payload["name"] == "PickTubeStorage"
    # a broken table refuses too, naming its line
    table = lab.root / "functions.txt"
    table.write_text(table.read_text().replace("CHANGES  holding=charger", "CHANGES  holding=home"))
    with pytest.raises(InputError, match=r"functions\.txt:\d+:\d+: ParkCharger: 'home' is not a "
                                         "value of holding"):
        lab.interp.invoke("ParkCharger")


def test_unmet_requires_refuse_the_call_with_the_attributes(lab):
    with pytest.raises(StateRefused) as e:
        lab.interp.invoke("HoldTubeSampler")
    assert str(e.value) == ("HoldTubeSampler refused: holding required false, current charger; "
                            "gripper required nunc, current empty")
    assert lab.sim.platform.record == [] and lab.sim.arm.record == []
    with pytest.raises(InputError, match="unknown function 'Probe'"):
        lab.script("Probe", "open\n")
        lab.interp.invoke("Probe")
    (lab.root / "seq" / "functions" / "OpenFridge.seq").unlink()  # listed, but no script
    with pytest.raises(InputError, match="no script 'OpenFridge'"):
        lab.machine.confirm("holding", "false")
        lab.interp.invoke("OpenFridge")


def test_one_run_at_a_time(lab):
    task = lab.interp.invoke("UnparkCharger")
    with pytest.raises(ScriptBusy, match="UnparkCharger is still running"):
        lab.interp.run("ParkCharger")
    lab.run(task)


def test_callif_checkstate_and_transform_scopes(lab):
    lab.script("Cond", "callif TRANS SMALL > 3mm Mark\ncallif TRANS BIG > 3mm Mark\n"
               "callif ROT BIG < 1 Mark\nsettrsf SMALL BIG\ncall UsesSmall\n")
    lab.script("Mark", "newtrsf LOCAL 0 0 1\nsettrsf LOCAL I\n")
    lab.script("UsesSmall", "callif TRANS SMALL >= 5mm Mark\n")
    lab.run(lab.interp.run("Cond"))
    marks = [e for e in lab.kinds("script_line") if e.payload["script"] == "Mark"]
    assert len(marks) == 2 * 3  # BIG > 3 mm, ROT 0 < 1 deg, and SMALL after settrsf
    # the next invocation reads the files again: SMALL is 2 mm again
    lab.events.clear()
    lab.run(lab.interp.run("UsesSmall"))
    assert [e.payload["script"] for e in lab.kinds("script_line")] == ["UsesSmall"]

    # checkstate in a function: REQUIRES checked at that line, CHANGES applied at once
    f = lab.root / "seq" / "functions" / "UnparkCharger.seq"
    f.write_text("checkstate REQUIRES fridge=closed CHANGES tubeempty=false\n"
                 "checkstate REQUIRES fridge=open\nmobile forward -250mm\n")
    with pytest.raises(ScriptRuntimeError) as e:
        lab.run(lab.interp.invoke("UnparkCharger"))
    assert e.value.line == 2
    assert e.value.cause == "checkstate refused: fridge required open, current closed"
    assert lab.sim.platform.record == []
    # what it changed on its way becomes unknown with what the table says it changes
    assert lab.machine.state["tubeempty"] == "unknown"
    assert lab.machine.state["holding"] == "unknown"
    assert lab.kinds("script_error")[-1].payload["unknown"] == ["holding", "tubeempty"]
