"""Coverage-guided fuzzing (atheris) of every parser of outside input, N seconds per target.

The targets, their allowed errors and their seeds are the registry of
``tests/fuzz_targets.py``. Each target runs in a subprocess of its own
(``atheris.Fuzz`` ends the process), instrumented for coverage (the
target's own modules, its ``cover``; never the numba-compiled ones), starting from its
seeds: the real files of the repository (``scripts/``, ``maps/``...), inputs
built from the code (a configuration file of every registered key, telegrams,
CAN frames) and ``tests/fuzz_corpus/<target>/`` (the regression inputs).

    .venv/bin/python bench/fuzz.py --seconds 120 [--target NAME ...] [--jobs 2]
        [--crash-dir DIR] [--corpus-dir DIR]

Per target it prints the executions, executions per second, coverage (edges)
and features of libFuzzer, the corpus it reached, and the crash, if any: the
crashing input is written to ``--crash-dir/<target>/`` (default
``/tmp/labbot-fuzz-crashes``) with the traceback beside it, and the exit code is
1. ``--corpus-dir`` keeps each target's grown corpus between runs (default: a
temporary one, dropped). The last line is a JSON object. The machine's other
load disturbs the execution rates.

Replay a crash: ``.venv/bin/python bench/fuzz.py --replay NAME FILE``.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
import traceback
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

def _numba_modules() -> list[str]:
    """Every module of the core that uses numba: its compiled functions' bytecode must stay
    as it is (numba cannot type atheris's probes)."""
    core = ROOT / "labbot_core"
    return sorted(".".join(p.relative_to(ROOT).with_suffix("").parts)
                  for p in core.rglob("*.py") if re.search(r"^\s*(from|import) numba",
                                                           p.read_text(), re.M))


#: compiled with numba; atheris instruments whole top-level packages (its ``include`` keeps
#: only the first name part), so these are excluded by name
NOT_INSTRUMENTED = _numba_modules()
#: an input slower than this (seconds) is a hang, reported like a crash
INPUT_TIMEOUT = 20


# -- the worker: one target, in its own process ------------------------------------

def worker(name: str, seconds: int, corpus: Path, artifacts: Path) -> None:
    import atheris

    from tests import fuzz_targets  # imports no labbot_core module by itself

    target = fuzz_targets.TARGETS[name]
    with atheris.instrument_imports(include=list(target.cover or ("labbot_core",)),
                                    exclude=NOT_INSTRUMENTED):
        seeds = target.seeds()
        for i, seed in enumerate(seeds):  # imports what the target uses, under instrumentation
            try:
                target.run(seed)
            except Exception:
                (artifacts / f"crash-seed-{i:03d}").write_bytes(seed)
                print(f"\n === Uncaught Python exception: ===\n"
                      f"{traceback.format_exc().strip().splitlines()[-1]}\n"
                      f"{traceback.format_exc()}", file=sys.stderr)
                sys.exit(1)
    for i, seed in enumerate(seeds):
        (corpus / f"seed-{i:03d}").write_bytes(seed)
    max_len = max([4096, *(len(s) for s in seeds)])

    def one(data: bytes) -> None:
        target.run(data)

    argv = [sys.argv[0], f"-max_total_time={seconds}", f"-artifact_prefix={artifacts}/",
            f"-timeout={INPUT_TIMEOUT}", f"-max_len={max_len}", "-rss_limit_mb=3072",
            "-print_final_stats=1", str(corpus)]
    atheris.Setup(argv, one)
    atheris.Fuzz()


# -- the driver: a subprocess per target, figures parsed from libFuzzer's output -----

_STAT = re.compile(r"^stat::(\w+):\s*(\d+)", re.M)
_PROGRESS = re.compile(r"^#(\d+)\s+\w+\s+cov: (\d+) ft: (\d+) corp: (\d+)/(\d+)(\w*)", re.M)


def run_target(name: str, seconds: int, crash_dir: Path, corpus_root: Path | None,
               python: str) -> dict:
    work = Path(tempfile.mkdtemp(prefix=f"labbot-fuzz-{name}-"))
    corpus = (corpus_root / name) if corpus_root else work / "corpus"
    corpus.mkdir(parents=True, exist_ok=True)
    artifacts = work / "artifacts"
    artifacts.mkdir()
    scratch = work / "scratch"
    scratch.mkdir()
    env = dict(os.environ, LABBOT_FUZZ_WORK=str(scratch), PYTHONHASHSEED="0")
    t0 = time.monotonic()
    try:
        proc = subprocess.run(
            [python, str(Path(__file__).resolve()), "--worker", name, "--seconds", str(seconds),
             "--corpus", str(corpus), "--artifacts", str(artifacts)],
            cwd=ROOT, env=env, capture_output=True, text=True, errors="replace",
            timeout=seconds + 120)
        out, code = proc.stdout + proc.stderr, proc.returncode
    except subprocess.TimeoutExpired as exc:
        out = "".join(x.decode(errors="replace") if isinstance(x, bytes) else (x or "")
                      for x in (exc.stdout, exc.stderr)) + "\nthe worker did not end in time"
        code = -9
    wall = time.monotonic() - t0
    stats = {k: int(v) for k, v in _STAT.findall(out)}
    progress = _PROGRESS.findall(out)
    last = progress[-1] if progress else None
    execs = stats.get("number_of_executed_units", int(last[0]) if last else 0)
    fuzz_time = max(1e-9, min(wall, float(seconds)))
    result = {
        "executions": execs,
        "exec_per_s": round(execs / fuzz_time, 1),
        "coverage": int(last[1]) if last else 0,
        "features": int(last[2]) if last else 0,
        "corpus": int(last[3]) if last else 0,
        "new_units": stats.get("new_units_added", 0),
        "seeds": len(list(corpus.glob("seed-*"))),
        "wall_s": round(wall, 1),
        "crashes": 0,
        "crash_files": [],
        "exit_code": code,
    }
    found = sorted(artifacts.iterdir())
    if code != 0 or found:
        result["crashes"] = max(1, len(found))
        dest = crash_dir / name
        dest.mkdir(parents=True, exist_ok=True)
        for f in found:
            shutil.copyfile(f, dest / f.name)
            result["crash_files"].append(str(dest / f.name))
        log = dest / f"log-{int(time.time())}.txt"
        log.write_text(out)
        result["log"] = str(log)
        tb = re.search(r"=== Uncaught Python exception: ===\n([^\n]+)", out)
        result["error"] = (tb.group(1).strip().splitlines()[-1] if tb
                           else out.strip().splitlines()[-1] if out.strip() else "no output")
    if not corpus_root:
        shutil.rmtree(work, ignore_errors=True)
    else:
        shutil.rmtree(artifacts, ignore_errors=True)
        shutil.rmtree(scratch, ignore_errors=True)
    return result


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seconds", type=int, default=60, help="fuzzing time per target")
    ap.add_argument("--target", action="append", help="a target (repeat); default: all")
    ap.add_argument("--jobs", type=int, default=1, help="targets fuzzed at the same time")
    ap.add_argument("--crash-dir", type=Path, default=Path(tempfile.gettempdir())
                    / "labbot-fuzz-crashes")
    ap.add_argument("--corpus-dir", type=Path, default=None,
                    help="keep each target's grown corpus here between runs")
    ap.add_argument("--list", action="store_true", help="list the targets and exit")
    ap.add_argument("--replay", nargs=2, metavar=("TARGET", "FILE"),
                    help="run one input through a target, with its traceback if it crashes")
    ap.add_argument("--worker", help=argparse.SUPPRESS)
    ap.add_argument("--corpus", type=Path, help=argparse.SUPPRESS)
    ap.add_argument("--artifacts", type=Path, help=argparse.SUPPRESS)
    args = ap.parse_args()

    if args.worker:
        worker(args.worker, args.seconds, args.corpus, args.artifacts)
        return 0

    from tests.fuzz_targets import TARGETS

    if args.list:
        for t in TARGETS.values():
            print(f"{t.name:16s} allowed: {', '.join(t.allowed) or 'nothing'}; {t.doc}")
        return 0
    if args.replay:
        TARGETS[args.replay[0]].run(Path(args.replay[1]).read_bytes())
        print("no crash")
        return 0
    names = args.target or list(TARGETS)
    unknown = [n for n in names if n not in TARGETS]
    if unknown:
        ap.error(f"unknown target(s) {', '.join(unknown)} (known: {', '.join(TARGETS)})")
    if args.seconds < 1:
        ap.error("--seconds must be at least 1")

    print(f"atheris, {args.seconds} s per target, {len(names)} target(s), {args.jobs} at a time")
    t0 = time.monotonic()
    with ThreadPoolExecutor(max_workers=max(1, args.jobs)) as pool:
        futures = {n: pool.submit(run_target, n, args.seconds, args.crash_dir, args.corpus_dir,
                                  sys.executable) for n in names}
        results = {n: f.result() for n, f in futures.items()}
    print(f"{'target':16s} {'execs':>9s} {'exec/s':>8s} {'cov':>6s} {'ft':>7s} {'corpus':>7s} "
          f"{'new':>5s} crashes")
    for n, r in results.items():
        print(f"{n:16s} {r['executions']:9d} {r['exec_per_s']:8.0f} {r['coverage']:6d} "
              f"{r['features']:7d} {r['corpus']:7d} {r['new_units']:5d} {r['crashes']}"
              + (f"  {r.get('error', '')}  -> {', '.join(r['crash_files']) or r['log']}"
                 if r["crashes"] else ""))
    crashes = sum(r["crashes"] for r in results.values())
    summary = {
        "bench": "fuzz",
        "seconds_per_target": args.seconds,
        "wall_s": round(time.monotonic() - t0, 1),
        "executions": sum(r["executions"] for r in results.values()),
        "crashes": crashes,
        "targets": {n: {k: v for k, v in r.items() if k != "log"} for n, r in results.items()},
    }
    print(json.dumps(summary))
    return 1 if crashes else 0


if __name__ == "__main__":
    sys.exit(main())
