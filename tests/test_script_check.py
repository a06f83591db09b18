"""``labbot check``: the shipped scripts pass; a broken copy gets every problem listed."""

import json
import os
import shutil
import subprocess
import sys

import pytest

from labbot_core.script.checker import check_dir
from tests.conftest import ROOT

SCRIPTS = ROOT / "scripts"


def labbot(*args):
    env = {**os.environ, "COLUMNS": "200"}
    return subprocess.run([sys.executable, "-m", "labconsole", *args], capture_output=True,
                          text=True, timeout=60, env=env)


def test_the_shipped_scripts_check_clean():
    report = check_dir(SCRIPTS)
    assert report.problems == []
    assert report.functions == 21
    r = labbot("check")
    assert r.returncode == 0, r.stderr
    assert "21 functions" in r.stdout and "no problems" in r.stdout


@pytest.fixture
def broken(tmp_path):
    root = tmp_path / "scripts"
    shutil.copytree(SCRIPTS, root, ignore=shutil.ignore_patterns("vision"))
    seq = root / "seq"
    (seq / "sub" / "Bad.seq").write_text(
        "# every kind of problem, one per line\n"
        "mvoe STORAGE\n"                              # 2 unknown command
        "move STORAGE * NOWHERE\n"                    # 3 unknown transform
        "call Missing\n"                              # 4 unknown sub-script
        "mobile move toaster\n"                       # 5 unknown device
        "confirmmodel fridge I\n"                     # 6 identity changed
        "centermodel storage D STORAGE * CAMERA_VIEW\n"  # 7 trsf not in the poseq
        "popspeed\n"                                  # 8 nothing pushed
        "checkstate REQUIRES gripper=full, lid=open\n"  # 9 bad value, unknown attribute
        "newtrsf STORAGE 0 0 0\n"                     # 10 shadows a file transform
        "selectslot storage free\n"                   # 11 arity
        "call Loop\n")                                # 12 recursion via Loop
    (seq / "sub" / "Loop.seq").write_text("call Bad\n")
    (seq / "sub" / "Colour.seq").write_text("centerregion magenta D STORAGE * D\n")
    vis = root / "vision" / "models"
    vis.mkdir(parents=True)
    for device in ("storage", "sampler", "centrifuge", "cedex", "pipette", "scanner"):
        (vis / f"{device}.toml").write_text(f'device = "{device}"\n')
    (root / "vision" / "colours.toml").write_text('[colour.red]\nhue = 10\n')
    with open(root / "transforms" / "tools.trsf", "a") as fh:
        fh.write("ABOVE 0 0 0\n")
    with open(root / "functions.txt", "a") as fh:
        fh.write("Dance REQUIRES holding=floor\n")
    return root


def test_a_broken_copy_gets_every_problem_and_exit_2(broken):
    r = labbot("check", str(broken))
    assert r.returncode == 2
    assert "Traceback" not in r.stderr
    bad = broken / "seq" / "sub" / "Bad.seq"
    tools = broken / "transforms" / "tools.trsf"
    n_functions = len((broken / "functions.txt").read_text().splitlines())
    n_tools = len(tools.read_text().splitlines())
    first_above = 1 + tools.read_text().splitlines().index(
        next(x for x in tools.read_text().splitlines() if x.startswith("ABOVE")))
    expected = [
        f"{broken / 'functions.txt'}:{n_functions}:24: Dance: 'floor' is not a value of holding "
        "(false, charger, sampler, pipette, centrifuge, cedex, fridge, scanner, storage, waste)",
        f"{bad}:2:1: unknown command 'mvoe' (did you mean 'move'?)",
        f"{bad}:3:16: move: unknown transform 'NOWHERE'",
        f"{bad}:4:6: call: no script 'Missing'",
        f"{bad}:5:13: mobile move: unknown device 'toaster'",
        f"{bad}:6:21: confirmmodel: 'I' is built in and cannot be changed",
        f"{bad}:6:14: confirmmodel: unknown device 'fridge' (vision models: cedex, centrifuge, "
        "pipette, sampler, scanner, storage)",
        f"{bad}:7:23: centermodel: the transform 'D' must appear exactly once, not inverted, in "
        "the position equation 'STORAGE * CAMERA_VIEW' (it is what the command changes)",
        f"{bad}:8:1: popspeed: nothing pushed in this script (each script pops only what it "
        "pushed)",
        f"{bad}:9:29: checkstate: 'full' is not a value of gripper (empty, nunc, cedex)",
        f"{bad}:9:35: checkstate: unknown attribute 'lid'",
        f"{bad}:10:9: newtrsf: 'STORAGE' is already a named transform",
        f"{bad}:11:24: selectslot: expected a transform name, got end of line",
        f"{broken / 'seq' / 'sub' / 'Loop.seq'}:1:6: call: recursion Bad -> Loop -> Bad (a script "
        "may not call itself, directly or not)",
        f"{broken / 'seq' / 'sub' / 'Colour.seq'}:1:14: centerregion: unknown colour 'magenta' "
        "(colours: red)",
        f"{tools}:{n_tools}:1: transform 'ABOVE' defined twice (first on line {first_above})",
    ]
    # the shipped fridge scripts look for the fridge's model, which this copy lacks
    fridge = [(f, k) for f in sorted((broken / "seq" / "functions").glob("*.seq"))
              for k, line in enumerate(f.read_text().splitlines(), 1)
              if line.split()[:2] in (["confirmmodel", "fridge"], ["centermodel", "fridge"])]
    assert len(fridge) == 4
    expected += [f"{f}:{k}:" for f, k in fridge]
    for text in expected:
        assert text in r.stderr, text
    assert f"{len(expected)} problems" in r.stderr


def test_json_output_and_missing_vision_notes(broken):
    shutil.rmtree(broken / "vision")
    r = labbot("check", str(broken), "--json")
    assert r.returncode == 2
    out = json.loads(r.stdout)
    assert {"file", "line", "column", "message"} == set(out["problems"][0])
    assert any("vision/models not found" in n for n in out["notes"])
    assert any("vision/colours.toml not found" in n for n in out["notes"])
    # without the vision files, device names fall back to the map's devices
    assert not any("unknown device 'fridge'" in p["message"] for p in out["problems"])


def test_not_a_directory(tmp_path):
    r = labbot("check", str(tmp_path / "none"))
    assert r.returncode == 2
    assert f"{tmp_path / 'none'}: not a directory of scripts" in r.stderr
