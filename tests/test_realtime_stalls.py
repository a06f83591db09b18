"""Nothing stops the real-time loop for long: no compilation once the robot is built.

The numba kernels compile on their first call (or load from the disk cache):
hundreds of milliseconds to seconds each. Every kernel is warmed when its
owner is built, before the clock runs; a kernel first compiled later would
stop the real-time loop on a live scan or on the platform's first move (it did:
two seconds, and the drives faulted). The check runs in a fresh process, so
that what other tests compiled cannot hide a missing warm-up.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

PROBE = r'''
import importlib, json
from numba.core.registry import CPUDispatcher
from labbot_core.api.robot import Robot
from labbot_core.config import load_config

MODULES = ["labbot_core.sim.lms200_emulator", "labbot_core.sim.raycast",
           "labbot_core.localization.kernels", "labbot_core.localization.detect",
           "labbot_core.hw.lms200.crc", "labbot_core.motion.controller"]

def compiled():
    out = {}
    for name in MODULES:
        for attr, f in vars(importlib.import_module(name)).items():
            if isinstance(f, CPUDispatcher):
                out[f"{name}.{attr}"] = sorted(str(s) for s in f.signatures)
    return out

robot = Robot(load_config(None, sim=True), realtime=False)
built = compiled()
robot.start()
job = robot.call("UnparkCharger")
robot.clock.run_for(40.0)
state = robot.job(job.id).state.value
later = compiled()
robot.close()
print(json.dumps({"kernels": len(built), "job": state,
                  "late": {k: [s for s in v if s not in built.get(k, [])]
                           for k, v in later.items() if v != built.get(k)}}))
'''


def test_no_kernel_compiles_after_the_robot_is_built():
    out = subprocess.run([sys.executable, "-c", PROBE], cwd=ROOT, capture_output=True,
                         text=True, timeout=600)
    assert out.returncode == 0, out.stderr[-3000:]
    report = json.loads(out.stdout.strip().splitlines()[-1])
    assert report["kernels"] >= 20            # the modules' kernels were all looked at
    assert report["job"] == "done"            # the platform moved: scans swept
    assert report["late"] == {}, report["late"]
