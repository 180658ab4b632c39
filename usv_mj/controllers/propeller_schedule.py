"""Open-loop propeller commands: a constant or a time schedule of shaft speeds.

``propeller_speed = [[0.0, 100.0, 70.0], [40.0, 60.0, 95.0]]``: rows [t [s], n_1 [rad/s], n_2
[rad/s], ...], times strictly increasing from 0; the command is held from each row's time to the
next (zero-order hold), as Fossen's ``otter.stepInput``. A row takes effect at its time within
``TIME_TOLERANCE`` (the loop's clock is a sum of physics steps: 20000 steps of 1 ms end a rounding
error away from 20 s, on either side).
"""
from __future__ import annotations

import numpy as np

from usv_mj.specs import SpecError, field, spec

__all__ = ["PropellerScheduleSpec", "PropellerSchedule", "TIME_TOLERANCE", "row_at", "check_times"]

TIME_TOLERANCE = 1e-9  # s


def row_at(times: np.ndarray, t: float) -> int:
    """Index of the last of the increasing ``times`` [s] that is <= t (within TIME_TOLERANCE); 0 before the first."""
    return max(int(np.searchsorted(times, t + TIME_TOLERANCE, side="right")) - 1, 0)


def check_times(rows, key: str) -> None:
    """A time table's rows [t, ...] start at t = 0 and increase; else :class:`SpecError` at ``key[i][0]``."""
    times = [row[0] for row in rows]
    if times[0] != 0.0:
        raise SpecError(f"{key}[0][0]", times[0], "expected 0.0 (the rows start at t = 0)")
    for i in range(1, len(times)):
        if times[i] <= times[i - 1]:
            raise SpecError(f"{key}[{i}][0]", times[i], f"expected a time > {times[i - 1]}")


@spec
class PropellerScheduleSpec:
    """Rows [t, n_1, ..., n_k]: shaft-speed commands held from time t."""

    propeller_speed: tuple[tuple[float, ...], ...] = field(unit="s, rad/s", min_len=1, max_len=10_000,
                                                           doc="rows [t, n_1, ..., n_k]; t from 0, increasing")

    def check(self) -> None:
        rows = self.propeller_speed
        width = len(rows[0])
        for i, row in enumerate(rows):
            if len(row) != width or width < 2:
                raise SpecError(f"propeller_speed[{i}]", list(row), f"expected [t, n_1, ..., n_k] with {max(width, 2)} entries")
        check_times(rows, "propeller_speed")


class PropellerSchedule:
    """``at(t)``: the commands of the last row whose time is <= t."""

    def __init__(self, spec: PropellerScheduleSpec):
        table = np.array(spec.propeller_speed, dtype=float)
        self.times, self.speeds = table[:, 0].copy(), table[:, 1:].copy()

    def at(self, t: float) -> np.ndarray:
        return self.speeds[row_at(self.times, t)]
