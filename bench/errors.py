"""The closed loop's error, in a module of its own: :mod:`bench.closed_loop` is compiled by the
native build (:mod:`bench.native`), and a compiled module cannot define a subclass of a built-in
exception other than ``Exception`` itself; it raises this one like any other."""

from __future__ import annotations


class ClosedLoopError(RuntimeError):
    """The plant, the controller or the driver failed at a tick; says which tick and time."""

    def __init__(self, tick: int, time_s: float, cause: BaseException) -> None:
        self.tick = tick
        self.time_s = time_s
        self.cause = cause
        super().__init__(
            f"failed at tick {tick} (t = {time_s:.2f} s): {type(cause).__name__}: {cause}"
        )
