"""The inner problem: the planar musculoskeletal model and the gait predictor.

IPOPT's linear algebra (MUMPS on CasADi's OpenBLAS) is small and sparse here; OpenBLAS's
threads only add spin-waiting (measured: 9.7 s → 6.5 s for one 25-interval solve, with a
second process on the other core). One thread per process, unless the user says
otherwise; parallelism comes from running several workers.
"""

import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS"):
    os.environ.setdefault(_var, "1")
