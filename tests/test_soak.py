"""The short soak (issue 10): two runs of the sample sequence with a fault each.

The accelerated simulated lab at its configured noise, people walking in the
aisles, every run faulted (``fault_share=1``), the operator acknowledging
obstacle stops once the field is clear. The long one is ``labbot soak --days
14 --every 4h --sim`` (docs/RELIABILITY.md).
"""

from __future__ import annotations

from pathlib import Path

import pytest

from labbot_core.api.robot import Robot
from labbot_core.api.soak import Soak, SoakReport, SoakSettings
from labbot_core.config import load_config
from labconsole.cli import main
from labconsole.cli.soak_cmd import _print

EVERY = 4 * 3600.0


@pytest.fixture(scope="module")
def soaked(tmp_path_factory: pytest.TempPathFactory) -> tuple[SoakReport, list[tuple]]:
    db = tmp_path_factory.mktemp("soak") / "labbot.db"
    cfg = load_config(sim=True, overrides={"sim.clock": "accelerated", "sim.seed": 4})
    robot = Robot(cfg, store_path=db)
    try:
        robot.start()
        settings = SoakSettings(days=2 * EVERY / 86400.0, every=EVERY, seed=4,
                                fault_share=1.0)
        report = Soak(robot, settings).run()
        ends = [(e.function, e.result) for e in robot.store.audit(kinds=["end"])]
    finally:
        robot.close()
    return report, ends


def test_two_faulted_runs_both_succeed_after_their_faults(soaked) -> None:
    report, _ends = soaked
    assert report.settings.runs == 2
    assert [r.state for r in report.runs] == ["done", "done"], [r.error for r in report.runs]
    assert all(r.fault is not None for r in report.runs), "every run gets a fault"
    assert all(r.resumed for r in report.runs)
    assert report.runs[1].requested_at == pytest.approx(report.runs[0].requested_at + EVERY)
    assert report.ok


def test_nothing_lost_or_duplicated(soaked) -> None:
    report, ends = soaked
    assert report.samples_recorded == report.samples_expected == 2
    assert report.duplicate_barcodes == 0
    assert report.functions_begun == report.functions_ended == len(ends)
    assert all(result == "done" for _f, result in ends), ends
    # one tube of each kind the sequence takes, per run
    assert report.consumables_used["barcode_tubes"] == 2
    assert report.consumables_used["nunc_tubes"] == 2


def test_the_report_names_runs_samples_memory_and_time(soaked, capsys) -> None:
    report, _ends = soaked
    _print(report)
    out = capsys.readouterr().out
    assert "2 of 2 succeeded" in out
    assert "2 recorded, 2 expected, 0 duplicated" in out
    assert "MB after the first run" in out and "days simulated in" in out
    assert "targets met" in out
    d = report.to_dict()
    assert d["faulted"] == 2 and d["faulted_resumed"] == 2 and d["ok"] is True


def test_a_bad_interval_is_refused_before_the_lab_starts(capsys, tmp_path: Path) -> None:
    assert main(["soak", "--sim", "--days", "1", "--every", "soon"]) == 2
    err = capsys.readouterr().err
    assert "--every 'soon': expected a positive duration" in err
    assert "Traceback" not in err
