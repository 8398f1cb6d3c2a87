"""A trajectory tabulated on the instants a simulation will ask for it: looked up there, evaluated
anywhere else.

A headless run at 1 kHz asks its reference for q_d, q̇_d (the simulation) and q̈_d (a
feed-forward controller) thousands of times, at instants known before it starts: MuJoCo's clock
adds the timestep once per physics step (``d->time += m->opt.timestep``), so the k-th control
instant is the float sum of k·substeps timesteps, which :func:`control_instants_s` reproduces
bit for bit. :class:`SampledTrajectory` evaluates the trajectory on those instants once (the
trajectories' own ``sample`` methods, vectorised and equal to their point-by-point evaluation)
and then answers each call with a dictionary look-up; at any other instant (a longer run, a live
session that restarted its trajectory) it asks the trajectory itself. The answers are therefore
exactly the trajectory's own.

Measured on the lab's 2-core machine: a look-up is ~0.1 µs where a quintic-Hermite spline (the
task-space circle) takes ~5–8 µs an instant.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np

from lab.errors import LabError


class Trajectory(Protocol):
    """What a trajectory gives at one instant (any :class:`lab.sim.reference.Reference`)."""

    def position_rad(self, t_s: float) -> np.ndarray: ...

    def velocity_rad_s(self, t_s: float) -> np.ndarray: ...

    def acceleration_rad_s2(self, t_s: float) -> np.ndarray: ...


def control_instants_s(timestep_s: float, substeps: int, periods: int) -> np.ndarray:
    """The times [s] a simulation from t = 0 reads at its first ``periods`` control periods:
    0, then the running float sum of the timestep, one addition per physics step (``substeps``
    a period), exactly as MuJoCo's clock advances (``np.add.accumulate`` adds in order).

    Args:
        timestep_s: MuJoCo's ``opt.timestep`` [s], > 0.
        substeps: Physics steps per control period, ≥ 1.
        periods: How many control instants, ≥ 0.

    Returns:
        Shape (periods,).
    """
    if not (timestep_s > 0 and substeps >= 1 and periods >= 0):
        raise LabError(
            f"control_instants_s needs timestep_s > 0, substeps >= 1 and periods >= 0, got "
            f"{timestep_s}, {substeps}, {periods}"
        )
    steps = np.full(periods * substeps, float(timestep_s))
    if steps.size:
        steps[0] = 0.0  # the clock before physics step j is 0 + h + … + h (j additions)
    clock = np.add.accumulate(steps)
    return np.ascontiguousarray(clock[::substeps])


def sample(trajectory: Trajectory, times_s: np.ndarray) -> tuple[np.ndarray, ...]:
    """(q_d, q̇_d, q̈_d) of ``trajectory`` at each of ``times_s``, each shape (N, n): the
    trajectory's own vectorised ``sample`` if it has one, else point by point."""
    own = getattr(trajectory, "sample", None)
    if own is not None:
        return tuple(own(times_s))
    rows = [
        (
            trajectory.position_rad(t),
            trajectory.velocity_rad_s(t),
            trajectory.acceleration_rad_s2(t),
        )
        for t in np.asarray(times_s, dtype=float).tolist()
    ]
    return tuple(np.array([row[j] for row in rows], dtype=float) for j in range(3))


class SampledTrajectory:
    """``trajectory`` tabulated at ``times_s`` (see the module docstring): the same q_d, q̇_d,
    q̈_d as the trajectory, at every instant, as read-only arrays of shape (n,).

    Args:
        trajectory: Any reference (position, velocity and acceleration of a time).
        times_s: The instants to tabulate [s], shape (N,), e.g. :func:`control_instants_s`.

    Attributes:
        trajectory: The trajectory itself.
        times_s: The tabulated instants [s], shape (N,).
        q_rad: q_d at each of them [rad], shape (N, n), read-only …
        qd_rad_s: … q̇_d [rad/s] …
        qdd_rad_s2: … and q̈_d [rad/s²].
    """

    def __init__(self, trajectory: Trajectory, times_s: np.ndarray) -> None:
        self.trajectory = trajectory
        self.times_s = np.array(times_s, dtype=float)
        self.times_s.flags.writeable = False
        tables = sample(trajectory, self.times_s)
        for table in tables:
            table.flags.writeable = False
        self.q_rad, self.qd_rad_s, self.qdd_rad_s2 = tables
        # One row view per instant, in lists: indexing a list is ~10× cheaper than an array.
        self._q, self._qd, self._qdd = (list(table) for table in tables)
        self._index = {t: k for k, t in enumerate(self.times_s.tolist())}

    def position_rad(self, t_s: float) -> np.ndarray:
        """q_d(t) [rad], shape (n,)."""
        k = self._index.get(t_s)
        return self.trajectory.position_rad(t_s) if k is None else self._q[k]

    def velocity_rad_s(self, t_s: float) -> np.ndarray:
        """q̇_d(t) [rad/s], shape (n,)."""
        k = self._index.get(t_s)
        return self.trajectory.velocity_rad_s(t_s) if k is None else self._qd[k]

    def acceleration_rad_s2(self, t_s: float) -> np.ndarray:
        """q̈_d(t) [rad/s²], shape (n,)."""
        k = self._index.get(t_s)
        return self.trajectory.acceleration_rad_s2(t_s) if k is None else self._qdd[k]
