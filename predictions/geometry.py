"""Propeller geometry: the blade (chord, thickness, twist, section), the hub, and
their inertia (thesis Sections 3.1.1, 3.1.8 and 4.1.1).

:func:`rotor_from_rig` reads the rig's ``propeller`` section once and returns a
:class:`Rotor`; everything else here is pure:

* :func:`blade_sections` -- the structural and geometric products at radial
  stations (:class:`~whirlrig.predictions.sections.BladeSections`);
* :func:`propeller_inertia` -- mass, J1 and J2 of eq. 3.50-3.51, hub included;
* :func:`gauss_stations` -- Gauss-Legendre nodes and weights on the blade.

Blade section: one decision, used everywhere
--------------------------------------------
The structural model of the thesis is an untwisted beam of *rectangular*
section c x t (Section 3.1.1, eq. 3.53-3.54), t being the real maximum
thickness. For the mass per length rho_b S(r) (eq. 3.44, 3.50-3.51) and the
traction stiffness E_b S(r) we use the **real airfoil area** S = k_A c t
(k_A = 0.6850 for the Clark-Y, computed from its coordinates), not the
rectangle c t:

* the propeller mass is what the pylon carries; the rectangle of the real
  thickness would put 1/k_A = 1.46 times the material into the blades;
  matching the 120 g with a rectangle instead would need an "equivalent"
  thickness of 0.685 t, and the table's thickness column would no longer be
  the blade's thickness;
* the thesis plots a cross-sectional area (Figure 4.3c) separately from the
  chord and thickness, i.e. it took S from the real section, not c t;
* I_x, I_z, I_y stay those of the rectangle c x t (eq. 3.53-3.54), as the
  thesis states. With the real thickness they overestimate the bending
  stiffness of a Clark-Y section (about 2x for I_x); that is the thesis's
  structural assumption, kept as it is.

The geometry table carries S in its ``area_m2`` column; a table without that
column falls back to the rectangle S = c t, and says so in ``Rotor.notes``.

Twist reference
---------------
``twist_deg`` in the table is the angle of the airfoil's *chord line* (the
angle reference of the polars) to the propeller plane: the gamma of
eq. 3.124. APC's pitch is that of the flat bottom; make_geometry.py adds the
Clark-Y flat-bottom-to-chord angle (2.10 deg). A rig ``pitch_m`` different
from the table's (``# pitch_m:`` header) shifts the twist as a helix:
gamma(r) = twist_table(r) + atan(P / 2 pi r) - atan(P_table / 2 pi r).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
from scipy.interpolate import PchipInterpolator

from ..base.errors import ConfigError
from .polars import LinearAirfoil, load_polar
from .tables import read_numeric_table
from .sections import BladeSections

__all__ = [
    "Rotor", "Material", "Hub", "BladeTable", "UniformBeam", "PropellerInertia",
    "rotor_from_rig", "blade_sections", "propeller_inertia", "gauss_stations",
    "load_blade_table", "hub_inertia", "airfoil_section_factors",
    "aspect_ratio", "finite_blade_correction", "load_performance_table", "packaged_performance",
]


# --------------------------------------------------------------------------------------
# small data types
# --------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Material:
    """Blade material (Table 4.2): E_b [Pa], G_b [Pa] (eq. 3.68 if not given), rho_b [kg/m3]."""

    young_Pa: float
    shear_Pa: float
    density_kg_m3: float
    poisson: float | None = None
    name: str = ""


@dataclass(frozen=True)
class Hub:
    """Rigid hub ring between ``inner_diameter_m`` and ``2 outer_radius_m``, axial ``thickness_m``."""

    inner_diameter_m: float
    outer_radius_m: float
    thickness_m: float
    density_kg_m3: float

    @property
    def inertia(self) -> tuple[float, float, float]:
        """(mass [kg], J1^h [kg.m2], J2^h [kg.m2]) at the propeller centre."""
        return hub_inertia(self.inner_diameter_m, self.outer_radius_m, self.thickness_m, self.density_kg_m3)


@dataclass(frozen=True)
class BladeTable:
    """A blade geometry table (``predictions/data/*_geometry.csv``).

    Attributes
    ----------
    r_m, chord_m, thickness_m, twist_rad : stations from the propeller centre [m], c, t [m],
        chord-line blade angle gamma [rad]
    area_m2 : section area S [m2] or None (then S = c t)
    pitch_m : the pitch the twist was made for (``# pitch_m:`` header) or None
    source : file name
    """

    r_m: np.ndarray
    chord_m: np.ndarray
    thickness_m: np.ndarray
    twist_rad: np.ndarray
    area_m2: np.ndarray | None
    pitch_m: float | None
    source: str


@dataclass(frozen=True)
class UniformBeam:
    """A blade given by its section properties (Table 3.1)."""

    chord_m: float
    linear_mass_kg_m: float
    section_polar_inertia_kg_m: float
    EI_out_of_plane_N_m2: float
    EI_in_plane_N_m2: float
    ES_N: float
    GI_torsion_N_m2: float


@dataclass(frozen=True)
class PropellerInertia:
    """Mass and inertia of the propeller at its centre (eq. 3.47, 3.50, 3.51).

    Attributes
    ----------
    mass_kg : m, blades and hub [kg]
    blade_mass_kg : all N blades [kg]
    hub_mass_kg : hub ring [kg]
    J1_kg_m2 : polar moment N int rho S r^2 dr + J1^h [kg.m2] (eq. 3.50)
    J2_kg_m2 : transverse moment N/2 int rho S r^2 dr + N/2 int rho I_y dr + J2^h [kg.m2] (eq. 3.51)
    J1_hub, J2_hub : hub contributions [kg.m2]
    """

    mass_kg: float
    blade_mass_kg: float
    hub_mass_kg: float
    J1_kg_m2: float
    J2_kg_m2: float
    J1_hub: float
    J2_hub: float


@dataclass(frozen=True)
class Rotor:
    """The propeller as the models see it, built once per rig by :func:`rotor_from_rig`.

    Attributes
    ----------
    n_blades : N
    radius_m : tip radius R [m]
    r_root_m : blade root (clamp) radius r0 [m] (Section 3.1.4)
    airfoil : section aerodynamics (:class:`~whirlrig.predictions.polars.Polar` or ``LinearAirfoil``)
    c3d : finite-blade correction C_3D of eq. A.5, or None for eq. A.6 (aspect ratio and local Mach)
    aspect_ratio : A = L^2 / S_tot (eq. A.6), L = R - r0, S_tot the blade planform area
    hub : the rigid hub ring
    blade_kind : "geometry" (table + material) or "uniform_beam" (section properties)
    twist_mode : "table" (from the geometry table), "free_stream" (gamma = atan(V / Omega r),
        per operating point, Table 3.1) or "zero"
    material : blade material (geometry blades) or None
    table : the geometry table or None
    beam : uniform-beam properties or None
    pitch_m : pitch the twist is shifted to (geometry blades) or None
    name : propeller model name
    notes : decisions taken while building (e.g. a fallback), for reports
    """

    n_blades: int
    radius_m: float
    r_root_m: float
    airfoil: Any
    c3d: float | None
    aspect_ratio: float
    hub: Hub
    blade_kind: str
    twist_mode: str
    material: Material | None = None
    table: BladeTable | None = None
    beam: UniformBeam | None = None
    pitch_m: float | None = None
    name: str = ""
    notes: tuple = ()
    _interp: dict = field(default_factory=dict, repr=False, compare=False)

    def __post_init__(self):
        if self.table is not None and not self._interp:
            t = self.table
            self._interp["chord"] = PchipInterpolator(t.r_m, t.chord_m, extrapolate=True)
            self._interp["thickness"] = PchipInterpolator(t.r_m, t.thickness_m, extrapolate=True)
            self._interp["twist"] = PchipInterpolator(t.r_m, t.twist_rad, extrapolate=True)
            area = t.area_m2 if t.area_m2 is not None else t.chord_m * t.thickness_m
            self._interp["area"] = PchipInterpolator(t.r_m, area, extrapolate=True)

    # -- distributions -------------------------------------------------------------------
    def _check_r(self, r) -> np.ndarray:
        r = np.asarray(r, dtype=float)
        tol = 1e-9 * max(self.radius_m, 1.0)
        if np.any(r < self.r_root_m - tol) or np.any(r > self.radius_m + tol) or not np.all(np.isfinite(r)):
            raise ValueError(f"radial stations must lie on the blade, {self.r_root_m:g} <= r <= {self.radius_m:g} m; "
                             f"got {float(np.nanmin(r)):g} .. {float(np.nanmax(r)):g} m")
        return r

    def chord(self, r) -> np.ndarray:
        """Chord c(r) [m]."""
        r = self._check_r(r)
        if self.beam is not None:
            return np.full(r.shape, self.beam.chord_m)
        return self._interp["chord"](r)

    def thickness(self, r) -> np.ndarray:
        """Maximum thickness t(r) [m] (0 for a blade given by its section properties)."""
        r = self._check_r(r)
        if self.beam is not None:
            return np.zeros(r.shape)
        return self._interp["thickness"](r)

    def area(self, r) -> np.ndarray:
        """Section area S(r) [m2] used for mass and traction (see module notes); NaN for a uniform beam."""
        r = self._check_r(r)
        if self.beam is not None:
            return np.full(r.shape, np.nan)
        return self._interp["area"](r)

    def twist(self, r) -> np.ndarray:
        """Blade angle gamma(r) of the polar's reference line to the propeller plane [rad] (eq. 3.124).

        NaN for ``twist_mode == "free_stream"`` (it depends on the operating point:
        use :meth:`twist_at`).
        """
        r = self._check_r(r)
        if self.twist_mode == "free_stream":
            return np.full(r.shape, np.nan)
        if self.twist_mode == "zero":
            return np.zeros(r.shape)
        g = self._interp["twist"](r)
        t = self.table
        if self.pitch_m is not None and t.pitch_m is not None and self.pitch_m != t.pitch_m:
            # shift as a helix of the new pitch (module notes)
            g = g + np.arctan(self.pitch_m / (2 * np.pi * r)) - np.arctan(t.pitch_m / (2 * np.pi * r))
        return g

    def twist_at(self, r, v_m_s: float, omega_rad_s: float) -> np.ndarray:
        """gamma(r) at one operating point: the table twist, 0, or atan(V / (Omega r)) (Table 3.1)."""
        if self.twist_mode == "free_stream":
            r = self._check_r(r)
            return np.arctan2(float(v_m_s), float(omega_rad_s) * r)
        return self.twist(r)

    @property
    def blade_length_m(self) -> float:
        return self.radius_m - self.r_root_m


# --------------------------------------------------------------------------------------
# pure helpers
# --------------------------------------------------------------------------------------
def gauss_stations(r_root: float, r_tip: float, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Gauss-Legendre nodes and weights on [r_root, r_tip].

    Returns
    -------
    r : (n,) nodes [m], increasing, strictly inside the interval
    w : (n,) weights [m]; ``sum(w * f(r))`` integrates f over the blade
    """
    if not (n >= 1 and r_tip > r_root):
        raise ValueError(f"gauss_stations needs n >= 1 and r_tip > r_root; got n={n}, [{r_root}, {r_tip}]")
    x, w = np.polynomial.legendre.leggauss(int(n))
    half = 0.5 * (r_tip - r_root)
    return r_root + half * (x + 1.0), w * half


def hub_inertia(inner_diameter_m: float, outer_radius_m: float, thickness_m: float,
                density_kg_m3: float) -> tuple[float, float, float]:
    """Mass and inertia of a hub ring (hollow cylinder) at its centre.

    m = rho pi (Ro^2 - Ri^2) h; J1^h = m (Ro^2 + Ri^2) / 2 (about the shaft);
    J2^h = m (3 (Ro^2 + Ri^2) + h^2) / 12 (about a diameter through the centre).

    Returns (mass [kg], J1^h [kg.m2], J2^h [kg.m2]).
    """
    ro = float(outer_radius_m)
    ri = 0.5 * float(inner_diameter_m)
    h = float(thickness_m)
    if ro <= ri or h <= 0 or density_kg_m3 <= 0:
        return 0.0, 0.0, 0.0
    m = density_kg_m3 * math.pi * (ro**2 - ri**2) * h
    return m, 0.5 * m * (ro**2 + ri**2), m * (3.0 * (ro**2 + ri**2) + h**2) / 12.0


def airfoil_section_factors(coords: np.ndarray) -> dict[str, float]:
    """Section figures of an airfoil from its unit-chord coordinates (x along the chord line).

    Returns a dict with
    ``t_over_c`` (maximum thickness, perpendicular to the chord, at one x),
    ``area_factor`` k_A = area / (c t) (area by the shoelace formula),
    ``flat_bottom_angle_rad`` -- the angle of the lower bitangent (the "flat bottom"
    line a propeller maker quotes pitch against) to the chord line, positive
    when the chord line is nose-up from the flat bottom, so that
    alpha_chord = alpha_flat_bottom + flat_bottom_angle, and
    ``flat_bottom_x`` -- the chordwise extent of that line's contact points.
    """
    xy = np.asarray(coords, dtype=float)
    x, y = xy[:, 0], xy[:, 1]
    area = 0.5 * abs(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))
    ile = int(np.argmin(x))
    up = xy[: ile + 1][::-1]      # LE -> TE
    lo = xy[ile:]                 # LE -> TE
    xs = np.linspace(0.0, 1.0, 2001)
    yu = np.interp(xs, up[:, 0], up[:, 1])
    yl = np.interp(xs, lo[:, 0], lo[:, 1])
    t_over_c = float(np.max(yu - yl))
    # lower convex hull of the lower surface (monotone chain): its longest edge is the flat bottom
    pts = lo[np.argsort(lo[:, 0], kind="stable")]
    hull: list = []
    for p in pts:
        while len(hull) >= 2:
            (x1, y1), (x2, y2) = hull[-2], hull[-1]
            if (x2 - x1) * (p[1] - y1) - (y2 - y1) * (p[0] - x1) <= 0:  # not a left turn: drop
                hull.pop()
            else:
                break
        hull.append(tuple(p))
    edges = [(hull[i], hull[i + 1]) for i in range(len(hull) - 1)]
    (xa, ya), (xb, yb) = max(edges, key=lambda e: e[1][0] - e[0][0])
    # the flat bottom rises towards the trailing edge in chord axes (nose-down line): the chord line
    # is nose-up from it by this angle
    angle = math.atan2(yb - ya, xb - xa)
    return {"t_over_c": t_over_c, "area_factor": float(area / t_over_c), "flat_bottom_angle_rad": angle,
            "flat_bottom_x": (float(xa), float(xb)), "area_over_c2": float(area)}


def aspect_ratio(rotor_or_chord, r_root: float | None = None, r_tip: float | None = None, n: int = 200) -> float:
    """Blade aspect ratio A = L^2 / S_tot of eq. A.6 (L = R - r0, S_tot = int c dr)."""
    if isinstance(rotor_or_chord, Rotor):
        rot = rotor_or_chord
        r, w = gauss_stations(rot.r_root_m, rot.radius_m, n)
        return rot.blade_length_m**2 / float(np.sum(w * rot.chord(r)))
    r, w = gauss_stations(r_root, r_tip, n)
    return (r_tip - r_root) ** 2 / float(np.sum(w * rotor_or_chord(r)))


def finite_blade_correction(aspect: float, mach) -> np.ndarray:
    """C_3D = A sqrt(1 - M^2) / (2 + A sqrt(1 - M^2)) (eq. A.6, Houbolt & Reed, elliptic lifting line)."""
    b = aspect * np.sqrt(np.clip(1.0 - np.asarray(mach, dtype=float) ** 2, 1e-6, None))
    return b / (2.0 + b)


def blade_sections(rotor: Rotor, r_m) -> BladeSections:
    """Structural and geometric properties at radial stations (eq. 3.44, 3.53, 3.54, 3.67).

    For a geometry blade: S(r) from the table (module notes), I_x = c t^3/12,
    I_z = c^3 t/12, I_y = I_x + I_z (rectangle, eq. 3.53-3.54); mass rho_b S,
    polar inertia rho_b I_y, E_b S, E_b I_x, E_b I_z, G_b I_y. For a uniform
    beam the products are those of the rig file; thickness is 0 and the twist
    NaN when it follows the free stream.
    """
    r = rotor._check_r(r_m)
    c = rotor.chord(r)
    tw = rotor.twist(r)
    if rotor.beam is not None:
        b = rotor.beam
        one = np.ones(r.shape)
        return BladeSections(
            r_m=r, chord_m=c, thickness_m=np.zeros(r.shape), twist_rad=tw,
            mass_per_length_kg_m=b.linear_mass_kg_m * one,
            polar_inertia_per_length_kg_m=b.section_polar_inertia_kg_m * one,
            EA_N=b.ES_N * one, EIx_N_m2=b.EI_out_of_plane_N_m2 * one, EIz_N_m2=b.EI_in_plane_N_m2 * one,
            GIy_N_m2=b.GI_torsion_N_m2 * one, r_root_m=rotor.r_root_m, r_tip_m=rotor.radius_m)
    mat = rotor.material
    t = rotor.thickness(r)
    S = rotor.area(r)
    Ix = c * t**3 / 12.0           # eq. 3.53
    Iz = c**3 * t / 12.0
    Iy = Ix + Iz                   # eq. 3.54
    return BladeSections(
        r_m=r, chord_m=c, thickness_m=t, twist_rad=tw,
        mass_per_length_kg_m=mat.density_kg_m3 * S,
        polar_inertia_per_length_kg_m=mat.density_kg_m3 * Iy,
        EA_N=mat.young_Pa * S, EIx_N_m2=mat.young_Pa * Ix, EIz_N_m2=mat.young_Pa * Iz,
        GIy_N_m2=mat.shear_Pa * Iy, r_root_m=rotor.r_root_m, r_tip_m=rotor.radius_m)


def propeller_inertia(rotor: Rotor, n: int = 200) -> PropellerInertia:
    """Propeller mass, J1 and J2 at its centre, hub included (eq. 3.50-3.51)."""
    r, w = gauss_stations(rotor.r_root_m, rotor.radius_m, n)
    bs = blade_sections(rotor, r)
    N = rotor.n_blades
    m_blade = float(np.sum(w * bs.mass_per_length_kg_m))
    i_r2 = float(np.sum(w * bs.mass_per_length_kg_m * r**2))
    i_y = float(np.sum(w * bs.polar_inertia_per_length_kg_m))
    mh, j1h, j2h = rotor.hub.inertia
    return PropellerInertia(
        mass_kg=N * m_blade + mh, blade_mass_kg=N * m_blade, hub_mass_kg=mh,
        J1_kg_m2=N * i_r2 + j1h,                        # eq. 3.50
        J2_kg_m2=0.5 * N * i_r2 + 0.5 * N * i_y + j2h,  # eq. 3.51
        J1_hub=j1h, J2_hub=j2h)


# --------------------------------------------------------------------------------------
# loaders (the only file I/O of this module)
# --------------------------------------------------------------------------------------
_GEOM_COLUMNS = ("r_m", "chord_m", "thickness_m", "twist_deg")


def load_blade_table(path: str | Path) -> BladeTable:
    """Read a blade geometry CSV.

    Format: ``#`` comment lines (a line ``# pitch_m: 0.330`` gives the pitch the twist
    was made for), a header with ``r_m, chord_m, thickness_m, twist_deg`` and
    optionally ``area_m2``, then one row per station, r increasing.
    """
    tab = read_numeric_table(path, _GEOM_COLUMNS, optional=("area_m2",), what="blade geometry CSV", checks={
        "chord_m": (lambda v: v > 0, "a positive value"), "area_m2": (lambda v: v > 0, "a positive value"),
        "r_m": (lambda v: v >= 0, "a value >= 0"), "thickness_m": (lambda v: v >= 0, "a value >= 0")})
    src, data = tab.source, tab.columns
    pitch = None
    for n, body in tab.comments:
        if body.lower().startswith("pitch_m:"):
            try:
                pitch = float(body.split(":", 1)[1].split()[0])
            except (ValueError, IndexError):
                raise ConfigError(src, f"line {n}, pitch_m", "a number of metres", body) from None
    if len(data["r_m"]) < 2:
        raise ConfigError(src, "<rows>", "at least 2 stations", len(data["r_m"]))
    r = data["r_m"]
    if np.any(np.diff(r) <= 0):
        k = int(np.nonzero(np.diff(r) <= 0)[0][0])
        raise ConfigError(src, f"line {tab.lines[k + 1]}, column 'r_m'", "radii increasing down the table", float(r[k + 1]))
    return BladeTable(r_m=r, chord_m=data["chord_m"], thickness_m=data["thickness_m"],
                      twist_rad=np.radians(data["twist_deg"]),
                      area_m2=data.get("area_m2"), pitch_m=pitch, source=src)


def rotor_from_rig(rig, *, unscaled: Rotor | None = None) -> Rotor:
    """The :class:`Rotor` of a validated rig, with the propeller's chord, twist and polar scales
    (:mod:`.propeller_scales`) applied last. ``unscaled`` (from :func:`unscaled_rotor_from_rig` of a rig
    with the same propeller files) skips the loading, as a study's worker does for its points."""
    from .propeller_scales import scale_rotor

    base = unscaled_rotor_from_rig(rig) if unscaled is None else unscaled
    return scale_rotor(base, rig.propeller, aspect_ratio)


def unscaled_rotor_from_rig(rig) -> Rotor:
    """The rotor of ``rig`` from its data files, without the propeller scales:
    :func:`~whirlrig.predictions.inputs.rotor_source` (the adapter, which resolves the data files
    against the rig file) then :func:`rotor_from_source`."""
    from .inputs import rotor_source

    return rotor_from_source(rotor_source(rig))


def rotor_from_source(src) -> Rotor:
    """Build the :class:`Rotor` from its typed source (``inputs.RotorSource``), loading its data files.

    Raises
    ------
    ConfigError
        when a data file is bad, or the geometry table does not cover the blade from
        ``propeller.hub_radius_m`` to ``propeller.radius_m`` (named in the rig file ``src.rig_file``).
    """
    R, r0 = src.radius_m, src.hub_radius_m
    if not R > r0:
        raise ConfigError(src.rig_file, "propeller.hub_radius_m", f"a blade root radius below propeller.radius_m ({R})", r0)
    notes = []
    hub = Hub(src.hub_inner_diameter_m, r0, src.hub_thickness_m, src.hub_density_kg_m3)
    airfoil = load_polar(src.polar_path) if src.polar_path is not None else LinearAirfoil(*src.linear_airfoil)
    material = table = beam = None
    pitch = None
    if src.blade_kind == "geometry":
        material = Material(*src.material)
        if material.shear_Pa is None:
            raise ConfigError(src.rig_file, "propeller.blade.material.shear_Pa",
                              "a shear modulus in Pa, or poisson so that G = E / (2 (1 + nu)) (eq. 3.68)", None)
        table = load_blade_table(src.geometry_path)
        tol = 5e-4
        if table.r_m[0] > r0 + tol or table.r_m[-1] < R - tol:
            raise ConfigError(src.rig_file, "propeller.radius_m / hub_radius_m",
                              f"a blade within the geometry table {src.geometry_path.name} ({table.r_m[0]:g} to "
                              f"{table.r_m[-1]:g} m)", f"{r0:g} to {R:g} m")
        if table.area_m2 is None:
            notes.append(f"{src.geometry_path.name} has no area_m2 column: section area S = c t (rectangle, eq. 3.53)")
        pitch = src.pitch_m
        if table.pitch_m is None:
            notes.append(f"{src.geometry_path.name} gives no '# pitch_m:' header: twist used as tabulated, pitch_m ignored")
        twist_mode = "table"
    else:
        beam = UniformBeam(*src.beam)
        twist_mode = src.twist_mode
    rotor = Rotor(n_blades=src.n_blades, radius_m=R, r_root_m=r0, airfoil=airfoil, c3d=src.c3d, aspect_ratio=math.nan,
                  hub=hub, blade_kind=src.blade_kind, twist_mode=twist_mode, material=material, table=table, beam=beam,
                  pitch_m=pitch if (table is not None and table.pitch_m is not None) else None,
                  name=src.name, notes=tuple(notes))
    # the aspect ratio needs the chord distribution: a second, cheap construction (the interpolants are reused)
    return replace(rotor, aspect_ratio=aspect_ratio(rotor))


def load_performance_table(path: str | Path) -> dict[str, np.ndarray]:
    """Read a propeller performance CSV (``predictions/data/*_performance_*rpm.csv``):
    ``#`` comments (``# rpm: N``), a header, numeric rows. Returns the columns by name
    plus ``"rpm"`` (float or NaN)."""
    tab = read_numeric_table(path, (), all_columns=True, keep_case=True, what="performance CSV")
    rpm = math.nan
    for n, body in tab.comments:
        if body.lower().startswith("rpm:"):
            try:
                rpm = float(body.split(":", 1)[1])
            except ValueError:
                raise ConfigError(tab.source, f"line {n}, rpm", "a number of rpm", body) from None
    res = dict(tab.columns)
    res["rpm"] = rpm
    return res


def packaged_performance(model: str, rpm: float) -> dict[str, np.ndarray] | None:
    """The manufacturer's performance table shipped for ``model`` at ``rpm`` (within 0.5 rpm), or None.

    Only the APC 15.75x13-3 at 1000 and 2000 rpm (thesis Tables D.1, D.2) is shipped.
    """
    if "15.75x13" not in model.replace(" ", ""):
        return None
    for r in (1000, 2000):
        if abs(float(rpm) - r) <= 0.5:
            f = resources.files("whirlrig.predictions") / "data" / f"apc_15_75x13_3_performance_{r}rpm.csv"
            if f.is_file():
                return load_performance_table(Path(str(f)))
    return None
