"""Generate ``clarky_polars.csv``: Clark-Y Cl, Cd, Cm against alpha and Reynolds number.

Run from the repository root (needs the optional extra ``polars``:
``pip install -e '.[polars]'``, i.e. NeuralFoil, which pulls AeroSandbox)::

    python predictions/data/make_polars.py            # writes predictions/data/clarky_polars.csv
    python predictions/data/make_polars.py --check    # compares with the stored file, writes nothing

Method: NeuralFoil (Sharpe & Hansman, a physics-informed neural network trained
on XFOIL; pure numpy, ships its weights), model size ``xlarge``, free transition
with n_crit = 9 (the Airfoil Tools / XFOIL polars the thesis used are n_crit 9),
incompressible. The airfoil is the UIUC Clark-Y of ``clarky_coordinates.txt``;
alpha is measured from the x axis of those coordinates, i.e. the chord line
(NeuralFoil rotates its internal normalisation back to the input frame).

Why not XFOIL: Debian's ``xfoil`` package crashed with a floating-point
exception on every analysis on the machine where this table was made.
NeuralFoil reproduces the Airfoil Tools XFOIL polar at Re 50 000 closely (see
``README.md`` in this folder for the numbers; ``tests/predictions/test_polars.py``
repeats the comparison whenever ``../shared/reference/clarky_xfoil_re50000.txt``
is present).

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
N_CRIT = 9.0
MODEL_SIZE = "xlarge"


def read_coordinates(path: Path = HERE / "clarky_coordinates.txt") -> np.ndarray:
    return np.loadtxt(path, comments="#")


def compute(coords: np.ndarray):
    import aerosandbox as asb
    import neuralfoil as nf

    af = asb.Airfoil(name="Clark-Y (UIUC clarky.dat)", coordinates=coords)
    rows, conf = [], {}
    for re in RE_LIST:
        out = nf.get_aero_from_airfoil(af, ALPHA_DEG, re, n_crit=N_CRIT, model_size=MODEL_SIZE)
        conf[re] = (float(np.min(out["analysis_confidence"])), float(np.mean(out["analysis_confidence"])))
        for a, cl, cd, cm in zip(ALPHA_DEG, out["CL"], out["CD"], out["CM"]):
            rows.append((re, a, float(cl), float(cd), float(cm)))
    return rows, conf, nf.__version__ if hasattr(nf, "__version__") else "?", asb.__version__


def write(rows, conf, nf_version, asb_version, path: Path) -> None:
    with open(path, "w", encoding="utf-8") as f:
        f.write("# Clark-Y section polars: lift, drag and quarter-chord moment coefficients against the angle of attack\n")
        f.write("# and the Reynolds number. Made by predictions/data/make_polars.py (see its docstring and README.md here).\n")
        f.write(f"# Method: NeuralFoil {nf_version} (AeroSandbox {asb_version}), model '{MODEL_SIZE}', n_crit {N_CRIT:g},\n")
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
    p.add_argument("--out", type=Path, default=HERE / "clarky_polars.csv")
    p.add_argument("--check", action="store_true", help="compare with the stored table instead of writing it")
    args = p.parse_args(argv)
    rows, conf, nfv, asbv = compute(read_coordinates())
    if args.check:
        lines = [ln for ln in args.out.read_text(encoding="utf-8").splitlines() if ln and not ln.startswith("#")]
        stored = np.array([[float(x) for x in ln.split(",")] for ln in lines[1:]])
        new = np.array(rows)
        diff = np.max(np.abs(stored - new), axis=0)
        print("max |stored - regenerated| per column (re, alpha, cl, cd, cm):", diff)
        return 0 if np.all(diff[2:] < 1e-4) else 1
    write(rows, conf, nfv, asbv, args.out)
    print(f"wrote {args.out} ({len(rows)} rows, {len(RE_LIST)} Reynolds numbers)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
