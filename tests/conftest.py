"""Settings of the test session, applied before any test module imports numpy.

One OpenBLAS thread per process. The suite's references make thousands of tiny LAPACK calls
(2x2 matrix exponentials, 3x3 solves), where a second BLAS thread only adds waiting: on a
loaded 2-core machine one such reference (``test_response._ref_settling``) took 0.2-8 s
with the default threads and 0.09 s with one. The results do not change. Subprocesses
(examples, the command line) inherit the setting.
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
