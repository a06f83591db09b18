"""The bounded logs of the simulated parts keep absolute indices while dropping old entries."""

import pytest

from labbot_core.boundedlog import BoundedLog


def test_indices_stay_absolute_after_old_entries_are_dropped() -> None:
    log: BoundedLog[int] = BoundedLog(3)
    for k in range(5):
        log.append(k)
    assert len(log) == 5 and log.first == 2
    assert list(log) == [2, 3, 4] and list(reversed(log)) == [4, 3, 2]
    assert log[-1] == 4 and log[2] == 2 and log[4] == 4
    assert log[3:] == [3, 4] and log[0:] == [2, 3, 4] and log[5:] == []
    n = len(log)
    log.append(5)
    assert log[n:] == [5]
    with pytest.raises(IndexError, match="entry 1 is not kept"):
        log[1]
    with pytest.raises(IndexError):
        log[6]


def test_a_log_compares_with_the_list_it_equals_while_nothing_was_dropped() -> None:
    log: BoundedLog[str] = BoundedLog(4)
    assert log == [] and not log
    log.append("a")
    assert log == ["a"] and log
    for x in "bcde":
        log.append(x)
    assert log != ["b", "c", "d", "e"]  # it has dropped "a": not the whole story
    with pytest.raises(ValueError):
        BoundedLog(0)
