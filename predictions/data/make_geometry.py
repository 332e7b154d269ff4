"""Generate ``apc_15_75x13_3_geometry.csv``: a reconstructed APC 15.75x13-3 blade.

Run from the repository root (numpy and scipy only)::

    python predictions/data/make_geometry.py            # writes the CSV, prints the figures
    python predictions/data/make_geometry.py --check    # compares with the stored file

The thesis plots the blade (Figure 4.3) but prints no table, so the blade is
rebuilt from what is published (README.md in this folder has the numbers):

1. **Airfoil figures** from the Clark-Y coordinates (``clarky_coordinates.txt``):
   t/c = 0.1171, area = k_A c t with k_A = 0.6913, and the angle of the flat
   bottom (lower bitangent, 26 % to 100 % chord) to the chord line: 2.106 deg.
2. **Twist**: APC quotes pitch against the flat bottom, beta(r) = atan(P / (2 pi r)),
   P = 0.330 m. The polars' angle reference is the chord line, which is nose-up
   from the flat bottom by 2.106 deg, so the stored chord-line blade angle is
   twist = beta + 2.106 deg (the gamma of eq. 3.124).
3. **Chord**: the shape c/R(r/R) of the published APC 14x13 (``apc_14x13_geometry_uiuc.txt``,
   PCHIP, held at its first value 0.143 inboard of r/R = 0.15), applied to
   R = 0.2 m with scale 1. Evidence for the scale: the thesis's own
   C_3D = 0.77 is eq. A.6 evaluated on its (APC) planform, A = L^2 / S_tot;
   scale 1 gives A = 6.85 and C_3D = 0.774 (0.77 to the printed two digits;
   exactly 0.770 would need 1.02, the rounding admits about 0.995-1.05).
   A second, conflicting anchor is APC's Reynolds number at 75 % radius in
   Tables D.1/D.2 (55 750 at 2000 rpm, V = 0), which implies c(0.75 R) =
   25.9 mm (scale 0.90; its velocity and reference chord are not documented).
   We keep the planform-integral evidence (like mass, an integral over the
   blade); c(0.75 R) is then 28.8 mm, Re(0.75 R) = 62 000 at 2000 rpm
   (+11 % on APC's figure). ``--chord-scale 0.9`` makes the Re-anchored blade.
4. **Thickness**: t/c falls from the root to the Clark-Y's 11.71 % at the tip,
   t/c(x) = 0.1171 + (tc_root - 0.1171) ((1 - x) / (1 - x0))^p, x = r/R,
   with tc_root and p solved so that the propeller mass (120 g, Table 4.3)
   and J1 (880.01 kg.mm2, Table 4.4) come out exactly, the hub ring included
   (7.87 mm to 38.1 mm diameter, 16.25 mm thick, 1700 kg/m3). J2 is then a check.
5. **Section area** S = k_A c t (real airfoil area; the decision and its reasons
   are in ``whirlrig.predictions.geometry``'s module notes).
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import numpy as np
from scipy.interpolate import PchipInterpolator
from scipy.optimize import fsolve

HERE = Path(__file__).resolve().parent
OUT = HERE / "apc_15_75x13_3_geometry.csv"

# Tables 4.2-4.4 and D.1-D.2 (shared/reference/thesis_values.yaml)
R = 0.200
R0 = 0.01905
N_BLADES = 3
PITCH = 0.330
RHO = 1700.0
HUB = dict(inner_diameter_m=0.00787, outer_radius_m=0.01905, thickness_m=0.01625, density_kg_m3=1700.0)
MASS = 0.120
J1 = 880.01e-6
J2 = 446.32e-6
RE75 = 55750.0            # Table D.2, 2000 rpm, V = 0 (Table D.1: 27 875 at 1000 rpm)
RPM75 = 2000.0
NU = 1.46e-5
DR = 0.002                # table spacing [m]
CHORD_SCALE = 1.0         # on the 14x13's c/R (docstring, step 3)


def _geometry_module():
    # the project is installed (pip install -e .); the generator reuses its pure helpers
    from whirlrig.predictions import geometry

    return geometry


def build(chord_scale: float | None = None):
    geo = _geometry_module()
    coords = np.loadtxt(HERE / "clarky_coordinates.txt", comments="#")
    af = geo.airfoil_section_factors(coords)
    tc_tip, k_area, delta = af["t_over_c"], af["area_factor"], af["flat_bottom_angle_rad"]

    ref = np.loadtxt(HERE / "apc_14x13_geometry_uiuc.txt", comments="#")
    x_ref = np.concatenate([[R0 / R], ref[:, 0]])
    c_ref = np.concatenate([[ref[0, 1]], ref[:, 1]])
    c_shape = PchipInterpolator(x_ref, c_ref)
    omega75 = RPM75 * 2 * math.pi / 60
    c75_apc = RE75 * NU / (omega75 * 0.75 * R)       # the Re-anchored chord at 0.75 R, for the record
    scale = CHORD_SCALE if chord_scale is None else chord_scale

    def chord(r):
        return scale * R * c_shape(r / R)

    def t_over_c(r, tc_root, p):
        x = r / R
        return tc_tip + (tc_root - tc_tip) * np.clip((1.0 - x) / (1.0 - R0 / R), 0.0, None) ** p

    mh, j1h, j2h = geo.hub_inertia(**HUB)
    rq, wq = geo.gauss_stations(R0, R, 400)

    def figures(tc_root, p):
        c = chord(rq)
        t = t_over_c(rq, tc_root, p) * c
        S = k_area * c * t
        iy = (c * t**3 + c**3 * t) / 12.0
        m = N_BLADES * RHO * np.sum(wq * S) + mh
        j1 = N_BLADES * RHO * np.sum(wq * S * rq**2) + j1h
        j2 = 0.5 * N_BLADES * RHO * np.sum(wq * S * rq**2) + 0.5 * N_BLADES * RHO * np.sum(wq * iy) + j2h
        return m, j1, j2

    sol, info, ier, msg = fsolve(lambda z: [figures(*z)[0] / MASS - 1, figures(*z)[1] / J1 - 1], [0.3, 1.0],
                                 full_output=True)
    if ier != 1:
        raise RuntimeError(f"thickness fit failed: {msg}")
    tc_root, p = (float(v) for v in sol)

    r = np.unique(np.concatenate([np.arange(R0, R, DR), [R]]))
    c = chord(r)
    t = t_over_c(r, tc_root, p) * c
    twist = np.degrees(np.arctan(PITCH / (2 * np.pi * r)) + delta)
    S = k_area * c * t
    meta = dict(scale=scale, c75=float(chord(np.array([0.75 * R]))[0]), c75_apc=c75_apc, tc_root=tc_root, p=p, tc_tip=tc_tip,
                k_area=k_area, delta_deg=math.degrees(delta), hub=(mh, j1h, j2h), fig=figures(tc_root, p))
    return r, c, t, twist, S, meta


def write(r, c, t, twist, S, meta, path: Path) -> None:
    m, j1, j2 = meta["fig"]
    with open(path, "w", encoding="utf-8") as f:
        f.write("# APC 15.75x13-3 blade, reconstructed (the thesis plots it in Figure 4.3 but prints no table).\n")
        f.write("# Made by predictions/data/make_geometry.py; provenance and numbers in predictions/data/README.md.\n")
        f.write("# r_m from the propeller centre; blade root (clamp) r0 = 0.01905 m, tip R = 0.200 m.\n")
        f.write(f"# twist_deg: chord-line blade angle = atan(P / 2 pi r) + {meta['delta_deg']:.3f} deg (Clark-Y flat bottom\n")
        f.write("#   to chord line), i.e. measured from the same line as the polars' alpha (eq. 3.124).\n")
        f.write(f"# chord: APC 14x13 c/R shape x {meta['scale']:.4f} (planform giving eq. A.6 C3D = 0.77), "
                f"c(0.75 R) = {meta['c75'] * 1e3:.2f} mm.\n")
        f.write(f"# thickness: t/c = {meta['tc_tip']:.4f} + ({meta['tc_root']:.4f} - {meta['tc_tip']:.4f})"
                f" ((1 - r/R) / (1 - r0/R))^{meta['p']:.4f}\n")
        f.write(f"# area_m2: real Clark-Y section area = {meta['k_area']:.4f} c t (used for mass and E S).\n")
        f.write(f"# with the hub ring: mass {m * 1e3:.3f} g (120 g), J1 {j1 * 1e6:.2f} kg.mm2 (880.01), "
                f"J2 {j2 * 1e6:.2f} kg.mm2 (446.32)\n")
        f.write(f"# pitch_m: {PITCH:.3f}\n")
        f.write("r_m,chord_m,thickness_m,twist_deg,area_m2\n")
        for row in zip(r, c, t, twist, S):
            f.write("{:.5f},{:.6f},{:.6f},{:.4f},{:.4e}\n".format(*row))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", type=Path, default=OUT)
    ap.add_argument("--chord-scale", type=float, default=None,
                    help="chord scale on the 14x13 c/R (default 1; 0.9 matches APC's Re at 0.75 R)")
    ap.add_argument("--check", action="store_true", help="compare with the stored file, write nothing")
    args = ap.parse_args(argv)
    r, c, t, tw, S, meta = build(args.chord_scale)
    m, j1, j2 = meta["fig"]
    print(f"chord scale {meta['scale']:.4f}, c(0.75R) {meta['c75'] * 1e3:.2f} mm "
          f"(APC's Re at 75 % R implies {meta['c75_apc'] * 1e3:.2f} mm), t/c root {meta['tc_root']:.4f}, "
          f"p {meta['p']:.4f}, k_A {meta['k_area']:.4f}, flat bottom {meta['delta_deg']:.3f} deg")
    print(f"mass {m * 1e3:.3f} g ({(m / MASS - 1) * 100:+.3f} %), J1 {j1 * 1e6:.3f} kg.mm2 ({(j1 / J1 - 1) * 100:+.3f} %), "
          f"J2 {j2 * 1e6:.3f} kg.mm2 ({(j2 / J2 - 1) * 100:+.3f} %)")
    if args.check:
        lines = [ln for ln in args.out.read_text(encoding="utf-8").splitlines() if ln and not ln.startswith("#")]
        stored = np.array([[float(x) for x in ln.split(",")] for ln in lines[1:]])
        new = np.column_stack([r, c, t, tw, S])
        d = np.max(np.abs(stored - new) / np.maximum(np.abs(new), 1e-12), axis=0)
        print("max relative difference per column:", d)
        return 0 if np.all(d < 1e-3) else 1
    write(r, c, t, tw, S, meta, args.out)
    print(f"wrote {args.out} ({len(r)} stations)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
