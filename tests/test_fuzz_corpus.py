"""Replay: every regression input of ``tests/fuzz_corpus/<target>/`` and every seed, in process.

A file in the corpus is the input of a crash fuzzing found (see docs/RELIABILITY.md); it
must now be handled: accepted, or refused with the target's documented error naming its
file and a line that exists. The seeds (the repository's real scripts, tables, maps,
vision files, and the built telegrams and CAN frames) must all pass too.
"""

from __future__ import annotations

import pytest

from tests.fuzz_targets import CORPUS, TARGETS, run

CASES = sorted((d.name, f) for d in CORPUS.iterdir() if d.is_dir()
               for f in d.iterdir() if f.is_file())


def test_every_corpus_directory_is_a_target():
    assert {d.name for d in CORPUS.iterdir() if d.is_dir()} <= set(TARGETS)
    assert len(CASES) >= 10


@pytest.mark.parametrize(("name", "path"), CASES, ids=[f"{n}/{p.name}" for n, p in CASES])
def test_a_regression_input_is_handled(name, path):
    run(name, path.read_bytes())


@pytest.mark.parametrize("name", sorted(TARGETS))
def test_every_seed_is_handled(name):
    seeds = TARGETS[name].seeds()
    assert seeds, f"{name} has no seeds"
    for seed in seeds:
        run(name, seed)
