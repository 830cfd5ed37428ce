"""The inner problem: the planar musculoskeletal model and the gait predictor.

IPOPT's linear algebra (MUMPS on CasADi's OpenBLAS) is small and sparse here; OpenBLAS's
threads only add spin-waiting, which slows a solve down when another process holds the
other cores. One thread per process, unless the user says otherwise; parallelism comes
from running several workers.
"""

import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS"):
    os.environ.setdefault(_var, "1")
