"""Build the whirl-flutter model of a rig: the one entry point of ``predictions``.

``build_model(rig)`` assembles everything that does not depend on the operating
point once (structural matrices, quadrature stations, propeller inertia,
polars); ``model.state_space(v, omega)`` then only rebuilds the BEMT inflow and
the aerodynamic matrices.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from ..base.errors import ModelError
from .eigen import SecondOrder, StateSpace, state_matrix
from .pylon import pylon_figures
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
        return self.core.name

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
                          float(v_m_s), float(omega_rad_s), sys)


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

    aero_enabled = bool(rig.aero.enabled) if aero is None else bool(aero)
    if flexible is None:
        flexible = uses_flexible_blades(rig)
    if flexible:
        try:
            from .flexible import build_flexible_model
        except ImportError as err:  # pragma: no cover - present once the flexible model lands
            raise ModelError(f"the flexible-blade model is not available ({err}); use --rigid-blades") from err
        return ModelView(build_flexible_model(rig, parts=parts), aero_enabled)
    rotor = rotor_from_rig(rig) if parts is None else parts.rotor
    inertia = propeller_inertia(rotor) if parts is None else parts.inertia
    py = pylon_figures(rig.pylon)
    r, w = gauss_stations(rotor.r_root_m, rotor.radius_m, int(rig.model.quadrature_points))
    core = RigidBladeModel(
        length_m=py.length_m,
        pylon_inertia_kg_m2=py.transverse_inertia_kg_m2,
        pylon_polar_inertia_kg_m2=py.polar_inertia_kg_m2,
        motor_mass_kg=float(rig.motor.mass_kg),
        propeller_mass_kg=inertia.mass_kg,
        J1_kg_m2=inertia.J1_kg_m2,
        J2_kg_m2=inertia.J2_kg_m2,
        stiffness_Nm_rad=(py.stiffness_pitch_Nm_rad, py.stiffness_yaw_Nm_rad),
        damping_N_m_s_rad=(py.damping_pitch_N_m_s_rad, py.damping_yaw_N_m_s_rad),
        n_blades=int(rig.propeller.blades),
        stations_m=r,
        weights_m=w,
        inflow_fn=inflow_function(rig, rotor, r) if parts is None else parts.inflow_fn,
        thrust_stiffness=bool(rig.aero.thrust_stiffness),
    )
    return ModelView(core, aero_enabled)
