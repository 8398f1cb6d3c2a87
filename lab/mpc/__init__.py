"""Linear model predictive control: the QP over a horizon, its OSQP solver, offset-free targets.

At every MPC instant, from the measured state x̂, solve over N steps of the sampled model
``x_{k+1} = A x_k + B (u_k + d)``

    min  Σ_{k<N} (x_k − x_s)ᵀ Q (x_k − x_s) + (u_k − u_s)ᵀ R (u_k − u_s)
         + (x_N − x_s)ᵀ P (x_N − x_s) + Σ ρ₁ s_k + ρ₂ s_k²
    s.t. x_0 = x̂,  u_min ≤ u_k ≤ u_max,  |u_k − u_{k−1}| ≤ Δu_max,
         q_min − s_k ≤ q_k ≤ q_max + s_k,  s_k ≥ 0

apply u_0, and repeat at the next instant (the receding horizon). P is the discrete Riccati
solution (:func:`lab.state_feedback_design.dlqr`), so with no constraint active the first input
is the discrete LQR's ``u_s − K (x̂ − x_s)``. (x_s, u_s) is the steady state that holds the
reference against the estimated disturbance d (:mod:`lab.mpc.offset_free`).

* :mod:`lab.mpc.problem`: the QP's matrices and vectors (sparse, states and inputs both
  decision variables, as OSQP is meant to be used).
* :mod:`lab.mpc.solver`: OSQP set up once, only the vectors updated each solve (warm start);
  a failure is a typed outcome, never an exception.
* :mod:`lab.mpc.offset_free`: the disturbance estimate and the steady-state target.
"""

from lab.mpc.offset_free import DisturbanceEstimator, SteadyStateTarget
from lab.mpc.problem import (
    MpcProblem,
    QpMatrices,
    QpVectors,
    QpVectorsBuilder,
    build_qp,
    qp_vectors,
)
from lab.mpc.solver import MpcSolution, OsqpMpc

__all__ = [
    "DisturbanceEstimator",
    "MpcProblem",
    "MpcSolution",
    "OsqpMpc",
    "QpMatrices",
    "QpVectors",
    "QpVectorsBuilder",
    "SteadyStateTarget",
    "build_qp",
    "qp_vectors",
]
