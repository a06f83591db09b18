"""Futures and coroutine tasks on the scheduler: long operations without threads.

A move, a script, a centrifuge run take simulated seconds to minutes. They
are written as ``async def`` coroutines that ``await`` futures (a move's end,
``scheduler.sleep(dt)``); a :class:`Task` steps the coroutine on the
scheduler's thread, so accelerated runs stay single-threaded and
deterministic. This is not asyncio: there is no event loop of its own, only
the scheduler.
"""

from __future__ import annotations

from collections.abc import Callable, Coroutine, Generator
from typing import TYPE_CHECKING, Any, Generic, TypeVar

if TYPE_CHECKING:
    from labbot_core.timing.clock import Clock

__all__ = ["CancelledError", "Future", "InvalidStateError", "Task"]

T = TypeVar("T")

_PENDING, _DONE, _CANCELLED = "pending", "done", "cancelled"


class CancelledError(Exception):
    """The awaited work was cancelled (an abort)."""


class InvalidStateError(Exception):
    """A future's result was set twice or read before it was ready."""


class Future(Generic[T]):
    """The outcome of work that ends later. Callbacks run on the scheduler."""

    def __init__(self, clock: Clock) -> None:
        self._clock = clock
        self._state = _PENDING
        self._result: T | None = None
        self._exception: BaseException | None = None
        self._callbacks: list[Callable[[Future[T]], None]] = []

    def done(self) -> bool:
        return self._state != _PENDING

    def cancelled(self) -> bool:
        return self._state == _CANCELLED

    def result(self) -> T:
        if self._state == _CANCELLED:
            raise CancelledError()
        if self._state == _PENDING:
            raise InvalidStateError("result is not ready")
        if self._exception is not None:
            raise self._exception
        return self._result  # type: ignore[return-value]

    def exception(self) -> BaseException | None:
        if self._state == _CANCELLED:
            raise CancelledError()
        if self._state == _PENDING:
            raise InvalidStateError("result is not ready")
        return self._exception

    def add_done_callback(self, fn: Callable[[Future[T]], None]) -> None:
        if self.done():
            self._clock.call_soon(fn, self)
        else:
            self._callbacks.append(fn)

    def _finish(self, state: str) -> None:
        self._state = state
        callbacks, self._callbacks = self._callbacks, []
        for fn in callbacks:
            self._clock.call_soon(fn, self)

    def set_result(self, value: T) -> None:
        if self.done():
            raise InvalidStateError("future already done")
        self._result = value
        self._finish(_DONE)

    def set_exception(self, exc: BaseException) -> None:
        if self.done():
            raise InvalidStateError("future already done")
        self._exception = exc
        self._finish(_DONE)

    def set_result_if_pending(self, value: T) -> None:
        if not self.done():
            self.set_result(value)

    def set_exception_if_pending(self, exc: BaseException) -> None:
        if not self.done():
            self.set_exception(exc)

    def cancel(self) -> bool:
        if self.done():
            return False
        self._finish(_CANCELLED)
        return True

    def adopt(self, other: Future[T]) -> None:
        """Take the outcome of the done future ``other`` (result, exception or
        cancellation), unless this one is done already."""
        if self.done():
            return
        if other.cancelled():
            self.cancel()
        elif other.exception() is not None:
            self.set_exception(other.exception())  # type: ignore[arg-type]
        else:
            self.set_result(other.result())

    def __await__(self) -> Generator[Future[T], None, T]:
        if not self.done():
            yield self
        return self.result()


class Task(Future[T]):
    """Steps a coroutine on the scheduler until it returns or raises."""

    def __init__(self, clock: Clock, coro: Coroutine[Any, Any, T], name: str = "") -> None:
        super().__init__(clock)
        self.name = name or getattr(coro, "__qualname__", "task")
        self._coro = coro
        self._waiting: Future[Any] | None = None
        self._cancel_requested = False
        clock.call_soon(self._step, None, None)

    def cancel(self) -> bool:
        """Throw :class:`CancelledError` into the coroutine at its current ``await``."""
        if self.done():
            return False
        self._cancel_requested = True
        waiting = self._waiting
        if waiting is not None:
            self._waiting = None
            waiting.cancel()
            self._clock.call_soon(self._step, None, CancelledError())
        return True

    def _step(self, value: Any, exc: BaseException | None) -> None:
        if self.done():
            return
        if self._cancel_requested and exc is None:
            exc = CancelledError()
        self._cancel_requested = False
        try:
            yielded = self._coro.throw(exc) if exc is not None else self._coro.send(value)
        except StopIteration as stop:
            self.set_result(stop.value)
            return
        except CancelledError:
            super().cancel()
            return
        except Exception as err:
            self.set_exception(err)
            return
        if not isinstance(yielded, Future):
            self._coro.close()
            self.set_exception(TypeError(f"task {self.name} awaited {yielded!r}, not a Future"))
            return
        self._waiting = yielded
        yielded.add_done_callback(self._wakeup)

    def _wakeup(self, fut: Future[Any]) -> None:
        if fut is not self._waiting:
            return  # cancelled while waiting; the cancel already rescheduled the step
        self._waiting = None
        if fut.cancelled():
            self._step(None, CancelledError())
            return
        err = fut.exception()
        if err is not None:
            self._step(None, err)
        else:
            self._step(fut.result(), None)
