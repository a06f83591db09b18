"""The whole sample-management sequence on the simulated lab, through the Robot.

Everything is real: the platform drives with its drivers, localization and
obstacle checks; the PA-10 model moves to the scripts' poses corrected by
the camera's pictures; the devices react to what the tool really does; the
state machine guards; the record is a SQLite file.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from labbot_core.api.robot import Robot
from labbot_core.api.runs import function_table, run_sequences
from labbot_core.api.types import JobState
from labbot_core.config import load_config
from labbot_core.script.sequence import SequenceStep
from labconsole.cli import main

SCRIPTS = Path(__file__).resolve().parents[1] / "scripts"


def _robot(tmp_path: Path, scripts: Path | None = None, **over: object) -> Robot:
    overrides: dict[str, object] = {"sim.clock": "accelerated", **over}
    if scripts is not None:
        overrides["script.dir"] = str(scripts)
    cfg = load_config(sim=True, overrides=overrides)
    return Robot(cfg, store_path=tmp_path / "labbot.db")


@pytest.mark.timeout(1500)
def test_the_whole_sequence_runs_and_leaves_a_sample(tmp_path: Path) -> None:
    robot = _robot(tmp_path, **{"sim.seed": 3})
    start_stock = robot.inventory.stock()
    start_attrs = robot.attributes()
    robot.start()
    try:
        [run] = run_sequences(robot)
        assert run.ok, run.error
        assert run.steps_done == run.steps == 27
        # back where it started: parked, the gripper empty, the fridge shut; Table II
        # leaves the last tube's attributes (a barcode tube; pipetting changes no attribute)
        after = robot.attributes()
        assert after == {**start_attrs, "barcode": "true", "tubeempty": "true"}
        assert after["holding"] == "charger" and after["gripper"] == "empty"
        dev = robot.parts.devices
        assert dev.charger.docked
        assert dev.fridge.lid == "closed" and not dev.fridge.alarm
        stored = [it for it in dev.fridge.rack.items if it is not None]
        assert len(stored) == 1
        tube = stored[0]
        # the supernatant pipetted off the centrifuged broth: 1.5 ml, no cells
        assert tube.volume == pytest.approx(1.5, abs=1e-6)
        assert tube.contents.get("cells", 0.0) == pytest.approx(0.0, abs=1e-9)
        assert dev.centrifuge.runs == 1 and dev.centrifuge.phase == "idle"
        assert all(it is None for it in dev.centrifuge.cage.items)
        assert len(dev.waste.items) == 2  # the last CEDEX cup and the spun Nunc tube
        assert len(dev.cedex.results) == 1
        # the books agree with the lab
        stock = robot.inventory.stock()
        assert stock["nunc_tubes"] == start_stock["nunc_tubes"] - 1
        assert stock["cedex_cups"] == start_stock["cedex_cups"] - 1
        assert stock["barcode_tubes"] == start_stock["barcode_tubes"] - 1
        assert stock["fridge_slots"] == start_stock["fridge_slots"] - 1
        assert stock["waste_room"] == start_stock["waste_room"] - 2
        # the sample record: the barcode read at the scanner, the CEDEX's figures of
        # the broth sampled at the sampler
        [smp] = run.samples
        assert smp["barcode"] == tube.barcode == dev.scanner.reads[-1][1]
        reading = dev.cedex.results[0]
        assert smp["cell_density"] == pytest.approx(reading.reading.viable_density)
        assert smp["t"] == pytest.approx(tube.sampled_at)
        truth = dev.culture.at(smp["t"])
        assert smp["cell_density"] == pytest.approx(truth.viable, rel=0.25)
        assert smp["viability"] == pytest.approx(100 * truth.viability, abs=5.0)
        assert [s.barcode for s in robot.store.samples()] == [smp["barcode"]]
        # every function recorded, begun and ended done
        ends = robot.store.audit(kinds=["end"])
        assert len(ends) == 25 and all(e.result == "done" for e in ends)
        # the arm met every target: the tool within 1 mm of it after the visual
        # compensation, and every motion inside the joint limits
        table = function_table([run])
        assert len(table) == 21
        errors = [e for f in run.functions for e in f["tool_errors_mm"]]
        assert errors and max(errors) < 1.0
        assert all(f.margin_deg is None or f.margin_deg > 0 for f in table)
    finally:
        robot.close()


def test_a_device_refusal_stops_the_function_with_its_cause(tmp_path: Path) -> None:
    robot = _robot(tmp_path)
    robot.start()
    try:
        # someone took the CEDEX's cups out by hand: the books still count them
        for slot, item in enumerate(robot.parts.devices.cedex.disk.items):
            if item is not None:
                robot.parts.devices.cedex.take(slot)
        job = robot.call("UnparkCharger")
        robot.clock.run_until_complete(robot._task, timeout=120)
        assert job.state is JobState.DONE
        job = robot.call("PickCedexCedex")
        robot.clock.run_until_complete(robot._task, timeout=600)
        assert job.state is JobState.FAILED
        assert "PickCedexCedex.seq" in job.error and "cedex" in job.error
        assert "empty" in job.error
        # the failure is on the record, the attributes it may have changed unknown
        [end] = robot.store.audit(kinds=["end"], function="PickCedexCedex")
        assert end.result == "failed" and "empty" in end.cause
        assert robot.attributes()["gripper"] == "unknown"
        # what was recorded before is still there
        [done] = robot.store.audit(kinds=["end"], function="UnparkCharger")
        assert done.result == "done"
    finally:
        robot.close()


def test_dry_run_checks_the_sequence_and_moves_nothing(tmp_path: Path) -> None:
    robot = _robot(tmp_path)
    try:
        before = (robot.attributes(), robot.inventory.stock(), robot.platform_ops.at)
        report = robot.dry_run()
        assert report.ok, report.first_failure
        functions = [s for s in report.steps if not s.step.startswith("wait")]
        assert len(functions) == 25
        arm_steps = [s for s in functions if s.motions]
        assert arm_steps and all(s.margin_deg is not None and s.margin_deg > 0
                                 for s in arm_steps)
        assert sum(s.path_m for s in functions) > 50.0
        assert (robot.attributes(), robot.inventory.stock(), robot.platform_ops.at) == before
        assert robot.parts.arm.margin_log == []
    finally:
        robot.close()


def test_dry_run_names_an_unmet_attribute(tmp_path: Path) -> None:
    robot = _robot(tmp_path)
    try:
        steps = [SequenceStep("function", n) for n in
                 ("UnparkCharger", "PickTubeStorage", "PlaceTubeAndCloseFridge")]
        report = robot.dry_run(steps)
        bad = report.first_failure
        assert bad is not None and bad.step == "PlaceTubeAndCloseFridge"
        assert "fridge" in bad.error and "open" in bad.error
        assert [s.ok for s in report.steps] == [True, True, False]
    finally:
        robot.close()


def test_dry_run_names_an_unreachable_target(tmp_path: Path) -> None:
    scripts = tmp_path / "scripts"
    shutil.copytree(SCRIPTS, scripts)
    trsf = scripts / "transforms" / "tools.trsf"
    text = trsf.read_text().replace(
        "SCAN_POSE       0        -0.06    0        180    0      0",
        "SCAN_POSE       0        -0.06    1.5      180    0      0")
    trsf.write_text(text)
    robot = _robot(tmp_path, scripts)
    try:
        report = robot.dry_run()
        bad = report.first_failure
        assert bad is not None and bad.step == "HoldTubeScanner"
        assert "HoldTubeScanner.seq" in bad.error and "reach" in bad.error
        done = [s.step for s in report.steps if s.ok]
        assert "PickTubeStorageBarcode" in done
    finally:
        robot.close()


def test_dry_run_refuses_when_consumables_run_out(tmp_path: Path) -> None:
    robot = _robot(tmp_path, **{"inventory.storage_barcode_full": 0})
    try:
        report = robot.dry_run()
        bad = report.first_failure
        assert bad is not None and bad.step == "PickTubeStorageBarcode"
        assert "barcode" in bad.error
    finally:
        robot.close()


@pytest.mark.parametrize("taken", [5, 23])
def test_every_storage_slot_is_reachable_in_and_out(tmp_path: Path, taken: int) -> None:
    # the soak found it: with five barcode tubes taken, the sixth sat so far out that
    # backing off above it left the arm's workspace; the scripts retreat via the view
    robot = _robot(tmp_path)
    try:
        for kind in ("nunc", "cedex", "barcode"):
            rack = robot.inventory.rack("storage", kind)
            for slot in range(rack.size):
                robot.inventory.confirm("storage", slot, "free" if slot < taken else "full",
                                        kind)
        for slot in range(min(taken, 19)):  # and the fridge's free slot as far on
            robot.inventory.confirm("fridge", slot, "full")
        report = robot.dry_run()
        assert report.ok, report.first_failure
    finally:
        robot.close()


def test_cli_dry_run_json(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["sequence", "--sim", "--dry-run", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["ok"] is True and out["first_failure"] is None
    assert len(out["steps"]) == 27
