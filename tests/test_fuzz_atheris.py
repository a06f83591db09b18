"""A bounded atheris run of every fuzz target: a few seconds each, in its own process.

``bench/fuzz.py --seconds 2 --target NAME`` instruments ``labbot_core``, runs the
target's seeds and corpus, then fuzzes; a crash makes it exit 1 with the input
saved. The long campaign is the same command with more seconds (docs/RELIABILITY.md).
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


@pytest.mark.parametrize("name", sorted(TARGETS))
def test_a_bounded_atheris_run_finds_no_crash(name, tmp_path):
    r = subprocess.run([sys.executable, str(ROOT / "bench" / "fuzz.py"), "--seconds",
                        str(SECONDS), "--target", name, "--crash-dir", str(tmp_path)],
                       capture_output=True, text=True, timeout=180, cwd=ROOT)
    summary = json.loads(r.stdout.strip().splitlines()[-1])
    figures = summary["targets"][name]
    crashes = sorted(p.name for p in tmp_path.rglob("*") if p.is_file())
    assert r.returncode == 0 and figures["crashes"] == 0, (figures.get("error"), crashes,
                                                            r.stdout[-2000:])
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
