"""The disturbances' torques and forces on a MuJoCo model, applied once per control period."""

from __future__ import annotations

import mujoco
import numpy as np

from lab.errors import LabError
from lab.sim.disturbances import Disturbance, PayloadChange, Push, SiteForce, TorqueStep


class ExternalForces:
    """Applies a simulation's disturbances to its ``MjData`` before each control period's steps.

    Joint torques (:class:`Push`, :class:`TorqueStep`) act through ``qfrc_applied``, a
    :class:`SiteForce` F at its site through ``xfrc_applied`` on the site's body with the moment
    ``(p_site − p_com) × F``, a :class:`PayloadChange` through its body's mass. What they amount
    to at the joints is ``τ_ext = Σ τ_joint + Jᵀ F`` [N·m].

    Args:
        model: The simulated model (its body masses change with a payload).
        data: Its data.
        dof_index: Where the actuated joints' velocities sit in ``data.qvel``.
    """

    def __init__(
        self, model: mujoco.MjModel, data: mujoco.MjData, dof_index: slice | np.ndarray
    ) -> None:
        self._model, self._data, self._dof_index = model, data, dof_index
        self._n = int(model.nu)  # one actuated joint per actuator
        self._jacp = np.zeros((3, model.nv))
        self._body_ids: dict[str, int] = {}
        self._site_ids: dict[str, int] = {}
        self.set(())

    def set(self, disturbances: tuple[Disturbance, ...]) -> None:
        """Apply ``disturbances`` from now on, in their order; a force or torque that is no
        longer among them stops acting at once."""
        self._payloads = tuple(d for d in disturbances if isinstance(d, PayloadChange))
        self._joint_torques = tuple(d for d in disturbances if isinstance(d, Push | TorqueStep))
        self._site_forces = tuple(d for d in disturbances if isinstance(d, SiteForce))
        #: Whether any disturbance is set (none: the simulation skips :meth:`apply`).
        self.active = bool(disturbances)
        #: Whether the last apply() left a site force in xfrc_applied.
        self._site_forces_set = False
        self._data.xfrc_applied[:] = 0.0
        self._data.qfrc_applied[self._dof_index] = 0.0

    def apply(self, t_s: float) -> list[float]:
        """Apply the disturbances acting at ``t_s``; return the joint torques they amount to
        [N·m], one per actuated joint (a site force counts as Jᵀ F)."""
        for payload in self._payloads:
            if t_s >= payload.time_s:
                self._model.body_mass[self._body_id(payload.body)] = payload.mass_kg
        external = np.zeros(self._n)
        if self._joint_torques:  # none: qfrc_applied stays as set() zeroed it
            for disturbance in self._joint_torques:
                external[disturbance.joint] += disturbance.torque_at(t_s)
            self._data.qfrc_applied[self._dof_index] = external
        if self._site_forces:
            # Pushes act for a moment of a run: between them, once xfrc_applied is cleared,
            # there is nothing to set (measured: the impedance lesson's run 315 → 286 ms).
            acting = [force for force in self._site_forces if force.active_at(t_s)]
            if acting or self._site_forces_set:
                external = external + self._apply_site_forces(acting)
            self._site_forces_set = bool(acting)
        values: list[float] = external.tolist()
        return values

    def _apply_site_forces(self, acting: list[SiteForce]) -> np.ndarray:
        """Set ``xfrc_applied`` for the site forces ``acting`` now (none: clear it); return
        Jᵀ F over the joints.

        Runs every control period while a force acts: plain floats for the moment and one
        reused Jacobian buffer (numpy's ``cross`` alone costs ~40 µs here)."""
        model, data = self._model, self._data
        data.xfrc_applied[:] = 0.0
        equivalent = np.zeros(model.nv)
        jacp = self._jacp
        for force in acting:
            site = self._site_id(force.site)
            body = int(model.site_bodyid[site])
            fx, fy, fz = force.force_n
            px, py, pz = (data.site_xpos[site] - data.xipos[body]).tolist()
            frc = data.xfrc_applied[body]
            frc[0] += fx
            frc[1] += fy
            frc[2] += fz
            frc[3] += py * fz - pz * fy
            frc[4] += pz * fx - px * fz
            frc[5] += px * fy - py * fx
            mujoco.mj_jacSite(model, data, jacp, None, site)
            equivalent += fx * jacp[0] + fy * jacp[1] + fz * jacp[2]
        result: np.ndarray = equivalent[self._dof_index]
        return result

    def _site_id(self, name: str) -> int:
        site = self._site_ids.get(name)
        if site is None:
            try:
                site = self._site_ids[name] = int(self._model.site(name).id)
            except KeyError:
                raise LabError(f"the model has no site {name!r} to push on") from None
        return site

    def _body_id(self, name: str) -> int:
        body = self._body_ids.get(name)
        if body is None:
            try:
                body = self._body_ids[name] = int(self._model.body(name).id)
            except KeyError:
                raise LabError(f"the model has no body {name!r} to carry a payload") from None
        return body
