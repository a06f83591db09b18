"""The whole sample sequence, seeded runs on the simulated lab (full sensor rates).

Each run is a fresh simulated lab with its own seed (the docking errors, the
devices' displacement, sensor noise, the culture's counts all differ) and
runs Table II's sequence through the Robot on the accelerated clock, with
every laser scan, CAN frame, gyro sample and camera frame produced and
processed. Reported: runs that succeed, simulated and wall duration per run
(their ratio: the real-time factor), the smallest workspace margin (degrees
to the nearest joint limit, along every arm path) per device, and the arm
tool's positioning error after visual compensation at each device (the
lateral distance of the tool from the slot, seat or needle axis when it
grasps, places or is raised onto the needle).

    python bench/sequence.py [--runs N] [--seed S] [--jobs J]

``--jobs`` runs that many labs in parallel processes (each measures its own
wall time; use 1 for the real-time factor of one lab on a quiet machine).
Targets (issue 7): 20 of 20 succeed, real-time factor >= 15, tool error p95
<= 1 mm. The last line printed is a JSON object with every figure.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from labbot_core.api.robot import Robot  # noqa: E402
from labbot_core.api.runs import run_sequences  # noqa: E402
from labbot_core.config import load_config  # noqa: E402


def one_run(seed: int) -> dict[str, Any]:
    cfg = load_config(sim=True, overrides={"sim.clock": "accelerated", "sim.seed": seed})
    with tempfile.TemporaryDirectory(prefix="labbot-bench-") as tmp:
        robot = Robot(cfg, store_path=Path(tmp) / "labbot.db")
        try:
            robot.start()
            [run] = run_sequences(robot)
        finally:
            robot.close()
    margins: dict[str, float] = {}
    errors: dict[str, list[float]] = {}
    for f in run.functions:
        dev = f.get("device") or "-"
        if f.get("margin_deg") is not None:
            margins[dev] = min(margins.get(dev, 180.0), f["margin_deg"])
        errors.setdefault(dev, []).extend(f.get("tool_errors_mm", []))
    return {"seed": seed, "ok": run.ok, "error": run.error, "steps_done": run.steps_done,
            "sim_s": run.sim_s, "wall_s": run.wall_s, "rtf": run.real_time_factor,
            "margins": margins, "errors": errors, "samples": len(run.samples)}


def pct(a: list[float], q: float) -> float:
    return float(np.percentile(a, q)) if a else float("nan")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=20)
    ap.add_argument("--seed", type=int, default=1, help="seed of the first run (then +1)")
    ap.add_argument("--jobs", type=int, default=1)
    args = ap.parse_args()
    seeds = [args.seed + k for k in range(args.runs)]
    results: list[dict[str, Any]] = []
    if args.jobs > 1:
        with ProcessPoolExecutor(args.jobs) as pool:
            for r in pool.map(one_run, seeds):
                results.append(r)
                _line(r)
    else:
        for s in seeds:
            r = one_run(s)
            results.append(r)
            _line(r)
    ok = [r for r in results if r["ok"]]
    margins: dict[str, float] = {}
    errors: dict[str, list[float]] = {}
    for r in results:
        for dev, m in r["margins"].items():
            margins[dev] = min(margins.get(dev, 180.0), m)
        for dev, es in r["errors"].items():
            errors.setdefault(dev, []).extend(es)
    every = [e for es in errors.values() for e in es]
    rtf = [r["rtf"] for r in results]
    print()
    print(f"succeeded {len(ok)} of {len(results)}")
    print(f"simulated duration per run: mean {np.mean([r['sim_s'] for r in results]):.0f} s; "
          f"wall: mean {np.mean([r['wall_s'] for r in results]):.1f} s")
    print(f"real-time factor: median {pct(rtf, 50):.1f}, min {min(rtf):.1f} "
          f"(target >= 15; {os.cpu_count()} cores, --jobs {args.jobs})")
    print(f"tool error after visual compensation: p95 {pct(every, 95):.3f} mm, max "
          f"{max(every) if every else float('nan'):.3f} mm over {len(every)} contacts "
          "(target p95 <= 1 mm)")
    print(f"{'device':12s} {'margin min deg':>15s} {'tool p95 mm':>12s} {'n':>4s}")
    for dev in sorted(set(margins) | set(errors)):
        es = errors.get(dev, [])
        print(f"{dev:12s} {margins.get(dev, float('nan')):15.1f} {pct(es, 95):12.3f} "
              f"{len(es):4d}")
    print(json.dumps({
        "runs": len(results), "succeeded": len(ok),
        "failures": [{"seed": r["seed"], "error": r["error"]} for r in results if not r["ok"]],
        "sim_s": [round(r["sim_s"], 1) for r in results],
        "wall_s": [round(r["wall_s"], 2) for r in results],
        "rtf_median": pct(rtf, 50), "rtf_min": min(rtf), "jobs": args.jobs,
        "tool_error_p95_mm": pct(every, 95), "tool_error_max_mm": max(every, default=None),
        "tool_error_p95_mm_by_device": {d: pct(es, 95) for d, es in errors.items() if es},
        "margin_min_deg_by_device": margins,
        "targets": {"succeeded": f"{len(results)} of {len(results)}", "rtf": 15,
                    "tool_error_p95_mm": 1.0},
    }))


def _line(r: dict[str, Any]) -> None:
    state = "ok" if r["ok"] else f"FAILED at step {r['steps_done'] + 1}: {r['error']}"
    print(f"seed {r['seed']:3d}: {state}; {r['sim_s']:.0f} s simulated in {r['wall_s']:.1f} s "
          f"(x{r['rtf']:.1f})", flush=True)


if __name__ == "__main__":
    main()
