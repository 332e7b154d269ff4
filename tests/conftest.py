"""Test-session setup shared by every test folder.

The matrices of this project are small (the flexible model's state matrix is 130 x 130):
multi-threaded BLAS only adds contention on a 2-core machine (a 130 x 130 eig took 1.5 s
instead of 18 ms under load). One BLAS thread per process, set before numpy is imported.
"""

import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")
os.environ.setdefault("MPLBACKEND", "Agg")
