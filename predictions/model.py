"""Build the whirl-flutter model of a rig: the one entry point of ``predictions``.

``build_model(rig)`` assembles everything that does not depend on the operating
point once (structural matrices, quadrature stations, propeller inertia,
polars); ``model.state_space(v, omega)`` then only rebuilds the BEMT inflow and
the aerodynamic matrices.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any, Protocol

import numpy as np

from ..base.errors import ModelError
from .eigen import SecondOrder, StateSpace, state_matrix
from .rigid import RigidBladeModel

__all__ = ["WhirlModel", "build_model", "rpm_to_rad_s", "uses_flexible_blades"]


def rpm_to_rad_s(rpm: float) -> float:
    return float(rpm) * 2.0 * np.pi / 60.0


class WhirlModel(Protocol):
    name: str
    dof_names: tuple
    theta_index: int
    psi_index: int

    @property
    def n_dof(self) -> int: ...

    def structural(self, omega_rad_s: float): ...

    def aero(self, v_m_s: float, omega_rad_s: float, inflow=None): ...


@dataclass(frozen=True)
class ModelView:
    """A model with the operating-point methods every caller uses."""

    core: Any
    aero_enabled: bool = True

    @property
    def name(self) -> str:
        kind = self.structure.kind if hasattr(self.core, "structure") or hasattr(self.core, "support") else None
        return self.core.name + (", beam pylon" if kind == "beam" else "")

    @property
    def n_dof(self) -> int:
        return self.core.n_dof

    @property
    def theta_index(self) -> int:
        return self.core.theta_index

    @property
    def psi_index(self) -> int:
        return self.core.psi_index

    @property
    def dof_names(self) -> tuple:
        return self.core.dof_names

    @property
    def pylon_indices(self) -> tuple:
        """Indices of the supporting structure's coordinates in y (the pylon share of a mode)."""
        return tuple(self.core.pylon_indices)

    @property
    def structure(self):
        return self.core.structure if hasattr(self.core, "structure") else self.core.support

    def tap_point_m(self) -> float:
        """Where a tap (and the twin's forcing) hits: the centre of mass of the heaviest tip body, measured
        from the pivot (the tube end for the torsion spring, where its masses sit)."""
        st = self.structure
        return st.length_m + st.tap_offset_m

    def tap_vectors(self) -> np.ndarray:
        """(n_dof, 2): generalised forces of a unit moment about the pivot in pitch and yaw, applied as a lateral
        force F = 1 / r at the tap point r (virtual work F du(r), with u(r) of :meth:`output_matrix`). For the
        torsion spring these are e_theta and e_psi: the tap is the same angular impulse as before."""
        O = self.output_matrix()
        r = self.tap_point_m()
        return np.stack([O[0] + O[2] / r, O[1] - O[3] / r], axis=1)

    def output_matrix(self) -> np.ndarray:
        """(4, n_dof): y -> (theta, psi, u_z0, u_y0) of the tip body (``Structure.outputs``): a point of the
        motor support at distance r ahead of the pivot moves by u_z = u_z0 + r theta, u_y = u_y0 - r psi."""
        out = np.zeros((4, self.n_dof))
        out[:, list(self.pylon_indices)] = self.structure.outputs
        return out

    def matrices(self, v_m_s: float, omega_rad_s: float, aero: bool | None = None) -> SecondOrder:
        M, C, K = self.core.structural(omega_rad_s)
        use_aero = self.aero_enabled if aero is None else aero
        if use_aero:
            Ca, Ka, _ = self.core.aero(v_m_s, omega_rad_s)
        else:
            Ca = np.zeros_like(M)
            Ka = np.zeros_like(M)
        return SecondOrder(M, C, K, Ca, Ka)

    def state_space(self, v_m_s: float, omega_rad_s: float, aero: bool | None = None) -> StateSpace:
        sys = self.matrices(v_m_s, omega_rad_s, aero)
        return StateSpace(state_matrix(sys), sys.n_dof, self.theta_index, self.psi_index,
                          float(v_m_s), float(omega_rad_s), sys, self.pylon_indices)


def uses_flexible_blades(rig) -> bool:
    sf = rig.model.shape_functions
    return sum(int(sf[k]) for k in ("in_plane_h", "traction_w", "out_of_plane_v", "torsion_t")) > 0


def build_model(rig, flexible: bool | None = None, aero: bool | None = None, *, parts=None) -> ModelView:
    """The whirl model of ``rig``.

    Parameters
    ----------
    rig : validated rig description (:func:`whirlrig.base.config.load_rig`)
    flexible : True for the flexible-blade model (Chapter 3), False for rigid blades;
        None: flexible when the rig asks for shape functions.
    aero : False to drop the aerodynamics (structural model only); None: the rig's ``aero.enabled``.
    parts : the propeller's :class:`~.flexible.PropellerParts` (with the blade structure for the
        flexible model) from a rig with the same propeller, to reuse instead of rebuilding them.
    """
    from .bemt import inflow_function
    from .geometry import gauss_stations, propeller_inertia, rotor_from_rig
    from .inputs import aero_options, structure_parts
    from .unsteady import hub_aero_fn

    opts = aero_options(rig)
    aero_enabled = opts.enabled if aero is None else bool(aero)
    if flexible is None:
        flexible = uses_flexible_blades(rig)
    if flexible:
        from .flexible import build_flexible_model

        return ModelView(build_flexible_model(rig, parts=parts), aero_enabled)
    rotor = rotor_from_rig(rig) if parts is None else parts.rotor
    inertia = propeller_inertia(rotor) if parts is None else parts.inertia
    sp = structure_parts(rig, inertia.mass_kg, inertia.J2_kg_m2)
    py = sp.inputs.figures
    r, w = gauss_stations(rotor.r_root_m, rotor.radius_m, int(rig.model.quadrature_points))
    core = RigidBladeModel(
        length_m=py.length_m,
        pylon_inertia_kg_m2=py.transverse_inertia_kg_m2,
        pylon_polar_inertia_kg_m2=py.polar_inertia_kg_m2,
        motor_mass_kg=sp.inputs.motor_mass_kg,
        propeller_mass_kg=inertia.mass_kg,
        J1_kg_m2=inertia.J1_kg_m2,
        J2_kg_m2=inertia.J2_kg_m2,
        stiffness_Nm_rad=(py.stiffness_pitch_Nm_rad, py.stiffness_yaw_Nm_rad),
        damping_N_m_s_rad=(py.damping_pitch_N_m_s_rad, py.damping_yaw_N_m_s_rad),
        n_blades=int(rig.propeller.blades),
        stations_m=r,
        weights_m=w,
        inflow_fn=inflow_function(rig, rotor, r) if parts is None else parts.inflow_fn,
        thrust_stiffness=opts.thrust_stiffness,
        support=sp.structure,
    )
    fn = hub_aero_fn(opts.unsteady_lift)
    if fn is not None:   # C(k) at Omega + the first structural frequency (predictions/unsteady.py)
        M, _, K = core.structural(0.0)
        w_ref = float(np.sqrt(max(np.min(np.linalg.eigvals(np.linalg.solve(M, K)).real), 0.0)))
        core = replace(core, aero_fn=hub_aero_fn(opts.unsteady_lift, w_ref))
    return ModelView(core, aero_enabled)
