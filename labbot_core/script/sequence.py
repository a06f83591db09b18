"""The sample-management sequence as staff write it: ``scripts/sequence.txt``.

One step a line, in order::

    # comment
    UnparkCharger                 a high-level function (see functions.txt)
    wait sampler                  wait until the sampler is done with what it holds
    wait centrifuge 300           ... or, on a robot that cannot ask, this many seconds

The robot acts as the process control system when it runs the whole
sequence (``labbot sequence``, a client's ``sequence`` call): it calls each
function in turn and waits where the file says. The file is re-read at each
run, like the scripts.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from pathlib import Path

from labbot_core.errors import InputError, Problem

__all__ = ["SEQUENCE_FILE", "SequenceStep", "load_sequence", "parse_sequence"]

SEQUENCE_FILE = "sequence.txt"

_NAME = re.compile(r"^[A-Za-z][A-Za-z0-9_]*$")


@dataclass(frozen=True)
class SequenceStep:
    kind: str                  # "function" or "wait"
    name: str                  # the function, or the device waited for
    seconds: float | None = None
    line: int = 0

    def __str__(self) -> str:
        if self.kind == "function":
            return self.name
        return f"wait {self.name}" + (f" {self.seconds:g}" if self.seconds is not None else "")


def parse_sequence(text: str, file: str = SEQUENCE_FILE) -> list[SequenceStep]:
    steps: list[SequenceStep] = []
    problems: list[Problem] = []
    for lineno, raw in enumerate(text.split("\n"), start=1):  # \n only, as in parse_script
        line = raw.split("#", 1)[0].strip()
        if not line:
            continue
        col = raw.index(line[0]) + 1
        words = line.split()
        if words[0] == "wait":
            if len(words) not in (2, 3) or not _NAME.match(words[1]):
                problems.append(Problem(file, lineno, "expected 'wait DEVICE [SECONDS]'", col))
                continue
            seconds = None
            if len(words) == 3:
                try:
                    seconds = float(words[2])
                except ValueError:
                    seconds = -1.0
                if not (seconds >= 0 and math.isfinite(seconds)):
                    problems.append(Problem(file, lineno, "expected seconds (a finite number "
                                            f">= 0), got {words[2]!r}",
                                            raw.index(words[2]) + 1))
                    continue
            steps.append(SequenceStep("wait", words[1], seconds, lineno))
        elif len(words) == 1 and _NAME.match(words[0]):
            steps.append(SequenceStep("function", words[0], None, lineno))
        else:
            problems.append(Problem(file, lineno, f"expected a function name or 'wait DEVICE', "
                                    f"got {line!r}", col))
    if not steps and not problems:
        problems.append(Problem(file, None, "the sequence has no steps"))
    if problems:
        raise InputError(problems)
    return steps


def load_sequence(root: str | Path) -> list[SequenceStep]:
    path = Path(root) / SEQUENCE_FILE
    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError as exc:
        raise InputError([Problem(str(path), None, f"not UTF-8 text ({exc.reason})")]) from None
    except OSError as exc:
        raise InputError([Problem(str(path), None, f"cannot read the sequence: "
                                                   f"{exc.strerror or exc}")]) from None
    return parse_sequence(text, str(path))
