"""Joint trajectories a controller tracks: a rest-to-rest quintic, a sum of sines, and a site
moving along a circle or a line in task space, turned into joint space once at construction.

Every trajectory here satisfies :class:`lab.sim.reference.Reference` (``position_rad``,
``velocity_rad_s``, ``acceleration_rad_s2`` of a time [s], each an array of shape (n,)), so it
can be passed as ``Simulation(..., reference=trajectory)`` and fed forward by a computed-torque
controller. Each call is a few µs (it runs 1000×/s): coefficients are computed once.

Task-space paths are resolved through the Jacobian, not by finite differences::

    x(q) = x_d(t)       (inverse kinematics on a time grid, warm-started point after point)
    q̇_d = J⁺ ẋ_d,       J⁺ = Jᵀ (J Jᵀ)⁻¹             (the minimum-norm joint velocity)
    q̈_d = J⁺ (ẍ_d − J̇ q̇_d) + (I − J⁺ J) J̇ᵀ (J Jᵀ)⁻¹ ẋ_d

For a non-redundant arm (J square, arm2 on the x–z plane) the last term vanishes and q̈_d is
the textbook J⁻¹ (ẍ_d − J̇ q̇_d). For a redundant arm (arm7: 7 joints, 3 task axes) it is the
part of q̈_d in J's null space that keeps q̇_d minimum-norm as J turns: q̇ = Jᵀ y with
y = (J Jᵀ)⁻¹ ẋ, so q̈ = J̇ᵀ y + Jᵀ ẏ, whose null-space part is (I − J⁺ J) J̇ᵀ y. Without it q̈_d
would still give the tool the right acceleration (J q̈ = ẍ − J̇ q̇) but would not be the
derivative of q̇_d (on the tests' arm7 circle it misses by 0.01 rad/s², 2 % of q̈). J⁺ is the
exact, undamped inverse, so that J q̇_d = ẋ_d holds exactly; damping would bend it near a
singular pose, which is refused instead (σ_min / σ_max of J below 1e-3).

Between grid points (q, q̇, q̈) are interpolated by a piecewise quintic Hermite polynomial
(:class:`JointSpline`), so the three stay exactly consistent: the velocity is the derivative
of the position, the acceleration that of the velocity.

Contents:
    :class:`Quintic`: rest-to-rest point to point in joint space.
    :class:`Sines`: a sum of sines per joint.
    :class:`JointSpline`: quintic Hermite through knots (t, q, q̇, q̈).
    :class:`TaskSpaceCircle`, :class:`TaskSpaceLine`: a site's circle or line, in joint space.
    :func:`resolve_task_path`: any task-space path (a :data:`TaskPath`) into a JointSpline.
    :class:`SampledTrajectory`: any of them tabulated on a run's control instants (each has a
        vectorised ``sample`` of many instants, the same floats as one instant at a time).
"""

from lab.trajectories.quintic import Quintic, quintic_blend
from lab.trajectories.resolve import TaskPath, resolve_task_path
from lab.trajectories.sampled import SampledTrajectory, control_instants_s, sample
from lab.trajectories.sines import Sines
from lab.trajectories.spline import JointSpline
from lab.trajectories.task_space import TaskSpaceCircle, TaskSpaceLine

__all__ = [
    "JointSpline",
    "Quintic",
    "SampledTrajectory",
    "Sines",
    "TaskPath",
    "TaskSpaceCircle",
    "TaskSpaceLine",
    "control_instants_s",
    "quintic_blend",
    "resolve_task_path",
    "sample",
]
