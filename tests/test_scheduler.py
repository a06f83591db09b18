import threading
import time

import pytest

from labbot_core.timing import CancelledError, Scheduler


def test_calls_run_in_time_order_and_fifo_for_ties():
    s = Scheduler()
    log = []
    s.call_at(2.0, log.append, "c")
    s.call_at(1.0, log.append, "a")
    s.call_at(1.0, log.append, "b")
    s.call_later(0.5, log.append, "first")
    s.run_until(10.0)
    assert log == ["first", "a", "b", "c"]
    assert s.now() == 10.0


def test_periodic_calls_keep_to_their_grid_and_cancel():
    s = Scheduler()
    times = []
    h = s.call_every(0.1, lambda: times.append(s.now()))
    s.run_until(1.0)
    assert len(times) == 10
    assert times[-1] == pytest.approx(1.0, abs=1e-12)
    # grid: k * period exactly, no accumulation of float error
    assert times[6] == 0.1 + 6 * 0.1
    h.cancel()
    s.run_until(2.0)
    assert len(times) == 10
    assert s.pending() == 0


def test_accelerated_time_jumps_over_idle_hours():
    s = Scheduler()
    fired = []
    s.call_at(3600.0 * 5, lambda: fired.append(s.now()))
    t0 = time.perf_counter()
    s.run_forever()
    assert fired == [18000.0]
    assert time.perf_counter() - t0 < 0.5


def test_same_program_same_trace():
    def trace():
        s = Scheduler()
        out = []
        s.call_every(0.3, lambda: out.append(("a", round(s.now(), 9))))
        s.call_every(0.2, lambda: out.append(("b", round(s.now(), 9))))
        s.run_until(3.0)
        return out
    assert trace() == trace()


def test_tasks_sleep_await_and_return():
    s = Scheduler()
    log = []

    async def child(x):
        await s.sleep(1.0)
        return x * 2

    async def parent():
        a = await s.spawn(child(3))
        log.append((s.now(), a))
        await s.sleep(0.5)
        return a + 1

    t = s.spawn(parent())
    assert s.run_until_complete(t) == 7
    assert log == [(1.0, 6)]
    assert s.now() == 1.5


def test_wait_for_times_out_on_clock_time():
    s = Scheduler()

    async def slow():
        await s.wait_for(s.sleep(10.0), 2.0)

    t = s.spawn(slow())
    with pytest.raises(TimeoutError):
        s.run_until_complete(t)
    assert s.now() == 2.0


def test_cancelling_a_task_throws_into_its_await():
    s = Scheduler()
    cleaned = []

    async def work():
        try:
            await s.sleep(100.0)
        except CancelledError:
            cleaned.append(s.now())
            raise

    t = s.spawn(work())
    s.call_at(1.0, t.cancel)
    s.run_until(200.0)
    assert t.cancelled()
    assert cleaned == [1.0]


def test_exception_in_a_task_reaches_the_awaiter():
    s = Scheduler()

    async def bad():
        await s.sleep(0.1)
        raise ValueError("boom")

    with pytest.raises(ValueError, match="boom"):
        s.run_until_complete(s.spawn(bad()))


def test_run_until_complete_reports_a_deadlock():
    s = Scheduler()
    with pytest.raises(RuntimeError, match="nothing left to run"):
        s.run_until_complete(s.future())


def test_failing_call_stops_the_run_unless_handled():
    s = Scheduler()
    s.call_at(1.0, lambda: 1 / 0)
    s.call_at(2.0, lambda: None)
    with pytest.raises(ZeroDivisionError):
        s.run_until(5.0)
    errors = []
    s2 = Scheduler(on_error=lambda exc, h: errors.append(type(exc)))
    s2.call_at(1.0, lambda: 1 / 0)
    ran = []
    s2.call_at(2.0, ran.append, 1)
    s2.run_until(5.0)
    assert errors == [ZeroDivisionError]
    assert ran == [1]


def test_realtime_paces_to_the_wall_clock():
    s = Scheduler(realtime=True)
    fired = []
    s.call_later(0.15, lambda: fired.append(time.monotonic()))
    t0 = time.monotonic()
    s.run_until(0.2)
    assert len(fired) == 1
    assert fired[0] - t0 >= 0.14
    assert time.monotonic() - t0 >= 0.19


def test_realtime_speed_factor():
    s = Scheduler(realtime=True, speed=10.0)
    t0 = time.monotonic()
    s.run_until(1.0)  # one clock second at ten times real time
    assert 0.09 <= time.monotonic() - t0 < 0.5


def test_realtime_accepts_calls_from_other_threads():
    s = Scheduler(realtime=True)
    got = threading.Event()
    thread = s.start_thread()

    def post():
        s.call_soon(got.set)

    threading.Timer(0.05, post).start()
    assert got.wait(2.0)
    s.stop()
    thread.join(2.0)
    assert not thread.is_alive()


def test_realtime_skips_missed_periods_instead_of_bunching():
    s = Scheduler(realtime=True)
    n = []

    def slow_tick():
        n.append(s.now())
        if len(n) == 1:
            time.sleep(0.12)  # miss a few 20 ms periods

    s.call_every(0.02, slow_tick)
    s.run_until(0.3)
    assert s.overruns >= 4
    assert len(n) <= 12


def test_accelerated_stop_ends_the_run_after_the_call_in_progress():
    s = Scheduler()
    log = []
    s.call_every(0.1, lambda: log.append(round(s.now(), 9)))
    s.call_at(0.35, s.stop)
    s.call_at(0.35, log.append, "after stop, same time")
    s.run_until(10.0)
    assert log == [0.1, 0.2, 0.3]
    assert s.now() == 0.35            # stopped: time stays where the stop was
    s.run_until(0.5)                  # the next run starts with what is still due
    assert log == [0.1, 0.2, 0.3, "after stop, same time", 0.4, 0.5]
    assert s.now() == 0.5 and s.calls == 7


def test_accelerated_calls_scheduled_now_run_after_those_already_due():
    s = Scheduler()
    log = []

    def first() -> None:
        log.append("first")
        s.call_soon(log.append, "soon")

    s.call_at(1.0, first)
    s.call_at(1.0, log.append, "second")
    h = s.call_every(0.5, log.append, "tick")
    s.call_at(1.2, h.cancel)
    s.run_until(3.0)
    assert log == ["tick", "first", "second", "tick", "soon"]
    assert s.now() == 3.0 and s.pending() == 0
