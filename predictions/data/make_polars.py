"""Generate ``clarky_polars.csv``: Clark-Y Cl, Cd, Cm against alpha and Reynolds number.

Run from the repository root (needs the optional extra ``polars``:
``pip install -e '.[polars]'``, i.e. NeuralFoil, which pulls AeroSandbox)::

    python predictions/data/make_polars.py            # writes both tables below
    python predictions/data/make_polars.py --check    # compares with the stored files, writes nothing

Two tables, identical but for the transition criterion n_crit (e^n method):

* ``clarky_polars.csv`` (the rigs' default): n_crit = 7. Mack's correlation
  n_crit = -8.43 - 2.4 ln(Tu) with the turbulence intensity of the ULiege
  tunnel, Tu = 0.15 % (thesis Table 5.1), gives 7.2. At the demonstrator's
  Reynolds numbers (2e4-6e4) the Clark-Y's lift is governed by laminar
  separation, so this matters: with n_crit 9 the BEMT's static thrust falls
  29 % short of APC's Table D.2, with n_crit 7 10 % (predictions/data/README.md).
* ``clarky_polars_ncrit9.csv``: n_crit = 9, the clean-tunnel value of the
  Airfoil Tools XFOIL polars the thesis used; it is the one compared with
  ``tests/data/clarky_xfoil_re50000.txt`` (same method settings).

Method: NeuralFoil (Sharpe & Hansman, a physics-informed neural network trained
on XFOIL; pure numpy, ships its weights), model size ``xlarge``, free transition,
incompressible. The airfoil is the UIUC Clark-Y of ``clarky_coordinates.txt``;
alpha is measured from the x axis of those coordinates, i.e. the chord line
(NeuralFoil rotates its internal normalisation back to the input frame).

Why not XFOIL: Debian's ``xfoil`` package crashed with a floating-point
exception on every analysis on the machine where this table was made.
NeuralFoil reproduces the Airfoil Tools XFOIL polar at Re 50 000 closely (see
``README.md`` in this folder for the numbers; ``tests/predictions/test_polars.py``
repeats the comparison against ``tests/data/clarky_xfoil_re50000.txt``).

Reynolds numbers: the demonstrator at 2000 rpm sees about 7e3 (root, at rest)
to 6.5e4 (0.6-0.8 R at 13 m/s); at the motor's 6000 rpm up to about 2e5. The
table spans 1e4 to 5e5; outside it the lookup clamps and the BEMT says so.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
RE_LIST = (1.0e4, 2.0e4, 3.0e4, 5.0e4, 7.5e4, 1.0e5, 1.5e5, 2.0e5, 3.0e5, 5.0e5)
ALPHA_DEG = np.round(np.arange(-10.0, 16.0 + 1e-9, 0.25), 2)
TABLES = {"clarky_polars.csv": 7.0, "clarky_polars_ncrit9.csv": 9.0}   # file -> n_crit
MODEL_SIZE = "xlarge"


def read_coordinates(path: Path = HERE / "clarky_coordinates.txt") -> np.ndarray:
    return np.loadtxt(path, comments="#")


def compute(coords: np.ndarray, n_crit: float):
    import aerosandbox as asb
    import neuralfoil as nf

    af = asb.Airfoil(name="Clark-Y (UIUC clarky.dat)", coordinates=coords)
    rows, conf = [], {}
    for re in RE_LIST:
        out = nf.get_aero_from_airfoil(af, ALPHA_DEG, re, n_crit=n_crit, model_size=MODEL_SIZE)
        conf[re] = (float(np.min(out["analysis_confidence"])), float(np.mean(out["analysis_confidence"])))
        for a, cl, cd, cm in zip(ALPHA_DEG, out["CL"], out["CD"], out["CM"]):
            rows.append((re, a, float(cl), float(cd), float(cm)))
    return rows, conf, nf.__version__ if hasattr(nf, "__version__") else "?", asb.__version__


def write(rows, conf, nf_version, asb_version, path: Path, n_crit: float) -> None:
    with open(path, "w", encoding="utf-8") as f:
        f.write("# Clark-Y section polars: lift, drag and quarter-chord moment coefficients against the angle of attack\n")
        f.write("# and the Reynolds number. Made by predictions/data/make_polars.py (see its docstring and README.md here).\n")
        f.write(f"# Method: NeuralFoil {nf_version} (AeroSandbox {asb_version}), model '{MODEL_SIZE}', n_crit {n_crit:g},\n")
        f.write("# free transition, incompressible. Airfoil: UIUC clarky.dat (clarky_coordinates.txt).\n")
        f.write("# alpha_deg is measured from the chord line (the x axis of the coordinates), as in Airfoil Tools' XFOIL polars.\n")
        f.write("# NeuralFoil analysis_confidence (min / mean over alpha) per Reynolds number:\n")
        for re, (cmin, cmean) in conf.items():
            f.write(f"#   Re {re:>9.0f}: {cmin:.2f} / {cmean:.2f}\n")
        f.write("re,alpha_deg,cl,cd,cm\n")
        for re, a, cl, cd, cm in rows:
            f.write(f"{re:.0f},{a:.2f},{cl:.5f},{cd:.6f},{cm:.5f}\n")


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--dir", type=Path, default=HERE, help="folder to write the tables in")
    p.add_argument("--check", action="store_true", help="compare with the stored tables instead of writing them")
    args = p.parse_args(argv)
    coords = read_coordinates()
    status = 0
    for name, n_crit in TABLES.items():
        out = args.dir / name
        rows, conf, nfv, asbv = compute(coords, n_crit)
        if args.check:
            lines = [ln for ln in out.read_text(encoding="utf-8").splitlines() if ln and not ln.startswith("#")]
            stored = np.array([[float(x) for x in ln.split(",")] for ln in lines[1:]])
            diff = np.max(np.abs(stored - np.array(rows)), axis=0)
            print(f"{name}: max |stored - regenerated| (re, alpha, cl, cd, cm) = {diff}")
            status |= int(not np.all(diff[2:] < 1e-4))
            continue
        write(rows, conf, nfv, asbv, out, n_crit)
        print(f"wrote {out} ({len(rows)} rows, {len(RE_LIST)} Reynolds numbers, n_crit {n_crit:g})")
    return status


if __name__ == "__main__":
    sys.exit(main())
