"""Scenarios: timed changes of FMU variables (fault injections), applied as a manipulator.

A :class:`Scenario` is handed to the execution as a manipulator, in the manner of libcosim's
scenario manager: the execution calls it before the steps it asks for, and the stepping loop
knows nothing of what it changes.

Timing rule: an event at time ``t`` [s] takes effect for the communication step starting at
grid point ``t_k``, ``k = ceil((t - t0) / h - 1e-9)``: the first grid point not earlier than
``t`` (see :meth:`cosim.execution.Execution.grid_index`). An event between grid points so
acts at the next one, never before its time. Rows recorded at ``t_k`` hold the values at the
end of the step ending at ``t_k``, i.e. from before the event. Events at or after the stop
time do not act in that run; events before the current time act before the next step.
Events due at the same grid point act in their given order.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Iterable, Union

from .execution import NEVER
from .system import Value, convert_value


@dataclass(frozen=True)
class Event:
    """Set ``variable`` (``"component.variable"``) to ``value`` at ``time`` [s]."""

    time: float
    variable: str
    value: Value


class Scenario:
    """Timed events applied before the communication steps they fall on.

    Targets must be settable during a run: unconnected inputs or tunable parameters, and values
    must fit their type (checked when a run starts). ``applied`` lists ``(grid time [s], event)`` as the events acted.

    Args:
        events: :class:`Event` objects or ``(time, variable, value)`` tuples.
        name: scenario name.
    """

    def __init__(self, events: Iterable[Event | tuple], name: str = ""):
        events = [e if isinstance(e, Event) else Event(float(e[0]), str(e[1]), e[2]) for e in events]
        self.events = sorted(events, key=lambda e: e.time)
        self.name = name
        self.applied: list[tuple[float, Event]] = []
        self._execution = None
        self._pending: list[tuple[int, Event]] = []

    def start(self, execution, k: int, k_end: int) -> int:
        """Check targets and values; return the grid index of the first pending event."""
        if execution is not self._execution:
            for e in self.events:
                execution.check_settable(e.variable)
                convert_value(e.value, execution.variable(e.variable)[1].type)
            self._execution = execution
            self._pending = [(execution.grid_index(e.time), e) for e in self.events]
            self._pending.reverse()
            self.applied = []
        return max(self._next(), k)

    def _next(self) -> int:
        return self._pending[-1][0] if self._pending else NEVER

    def commence(self, k: int, t: float) -> int:
        """Apply every event due at or before grid index ``k`` (time ``t`` [s])."""
        pending = self._pending
        while pending and pending[-1][0] <= k:
            _, event = pending.pop()
            self._execution.set_value(event.variable, event.value)
            self.applied.append((t, event))
        return self._next()


def as_scenario(scenario: Union[Scenario, Iterable[Event | tuple], None]) -> Scenario | None:
    """A :class:`Scenario` from a Scenario, an iterable of events, or None."""
    if scenario is None or isinstance(scenario, Scenario):
        return scenario
    return Scenario(scenario)


class TimeTable:
    """Manipulator: ``variable = f(t)`` before every step, ``f`` a pure function of time [s].

    The execution may ask for the values of a block of steps at once (:meth:`values`, at the
    grid times ``t_k = t0 + k h``, the times :meth:`commence` is called with) and set them
    from its C step loop (:mod:`cosim.native`) instead of calling :meth:`commence` every step:
    the same values, set at the same points, without a Python call per step.  ``f`` must
    depend on ``t`` only (no state carried from one call to the next).

    Args:
        variable: ``"component.variable"``, a Real or Integer input or tunable parameter.
        function: ``f(t)`` [the variable's unit].
    """

    native_table = True
    """Marks a time table for the C step loop (any other manipulator stays a Python hook, even
    one that happens to have ``values`` and ``variable`` attributes)."""

    def __init__(self, variable: str, function):
        self.variable, self.function = variable, function

    def start(self, execution, k: int, k_end: int) -> int:
        self._set = execution.setter(self.variable)
        self._grid = (execution.start_time, execution.step_size)
        return k

    def commence(self, k: int, t: float) -> int:
        self._set(self.function(t))
        return k + 1

    def values(self, k: int, n: int) -> list:
        """``f(t_i)`` for the ``n`` steps from grid index ``k`` on (``t_i = t0 + i h``)."""
        t0, h = self._grid
        f = self.function
        return [f(t0 + i * h) for i in range(k, k + n)]
