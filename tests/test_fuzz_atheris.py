"""A bounded atheris run of every fuzz target: a few seconds each, in its own process.

``bench/fuzz.py --seconds 2 --jobs 2`` runs every target in its own process,
instrumenting the target's modules, running its seeds and corpus, then fuzzing; a
crash makes it exit 1 with the input saved. The long campaign is the same command
with more seconds (docs/RELIABILITY.md).
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from tests.fuzz_targets import TARGETS

ROOT = Path(__file__).resolve().parent.parent
SECONDS = 2


@pytest.fixture(scope="module")
def bounded_run(tmp_path_factory):
    """One bench run of every target, two at a time (the suite's budget is ~40 s)."""
    crash_dir = tmp_path_factory.mktemp("crashes")
    r = subprocess.run([sys.executable, str(ROOT / "bench" / "fuzz.py"), "--seconds",
                        str(SECONDS), "--jobs", "2", "--crash-dir", str(crash_dir)],
                       capture_output=True, text=True, timeout=600, cwd=ROOT)
    return r, json.loads(r.stdout.strip().splitlines()[-1]), crash_dir


@pytest.mark.parametrize("name", sorted(TARGETS))
def test_a_bounded_atheris_run_finds_no_crash(name, bounded_run):
    r, summary, crash_dir = bounded_run
    figures = summary["targets"][name]
    crashes = sorted(p.name for p in (crash_dir / name).rglob("*") if p.is_file()) \
        if (crash_dir / name).exists() else []
    assert figures["crashes"] == 0, (figures.get("error"), crashes, r.stdout[-2000:])
    # the fuzzer ran: seeds loaded, inputs executed, coverage measured
    assert figures["seeds"] >= 1
    assert figures["executions"] > figures["seeds"]
    assert figures["coverage"] > 0


def test_a_crash_is_saved_and_fails_the_run(tmp_path, monkeypatch):
    # a target that crashes on its first seed: the bench must report it, save the input
    # and exit non-zero (run through the worker with a registry patched by a sitecustomize)
    hook = tmp_path / "hook"
    hook.mkdir()
    (hook / "sitecustomize.py").write_text(
        "import tests.fuzz_targets as ft\n"
        "def boom(data):\n"
        "    if data.startswith(b'#'):\n"
        "        raise IndexError('planted')\n"
        "t = ft.TARGETS['sequence']\n"
        "ft.TARGETS['sequence'] = ft.Target(t.name, boom, t.allowed, t.doc, t.seeds)\n")
    env = {"PYTHONPATH": f"{hook}:{ROOT}", "PATH": "/usr/bin:/bin"}
    r = subprocess.run([sys.executable, str(ROOT / "bench" / "fuzz.py"), "--seconds", "2",
                        "--target", "sequence", "--crash-dir", str(tmp_path / "crashes")],
                       capture_output=True, text=True, timeout=180, cwd=ROOT, env=env)
    assert r.returncode == 1, r.stdout + r.stderr
    summary = json.loads(r.stdout.strip().splitlines()[-1])
    figures = summary["targets"]["sequence"]
    assert summary["crashes"] == 1 and figures["crashes"] == 1
    assert "IndexError: planted" in figures["error"]
    saved = [Path(f) for f in figures["crash_files"]]
    assert saved and all(f.parent == tmp_path / "crashes" / "sequence" for f in saved)
    assert saved[0].read_bytes().startswith(b"#")
