"""Our processes run BLAS on one thread, whatever BLAS libraries were loaded before ours
(see vsr_sim/__init__.py): results must not depend on the core count of the host."""
import os
import subprocess
import sys

SCRIPT = """
import numpy, scipy.linalg
import vsr_sim
from threadpoolctl import threadpool_info
print(sorted((i["internal_api"], i["num_threads"]) for i in threadpool_info() if i["user_api"] == "blas"))
"""


def test_blas_runs_on_one_thread():
    env = {k: v for k, v in os.environ.items() if k not in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS")}
    out = subprocess.run([sys.executable, "-c", SCRIPT], env=env, capture_output=True, text=True, check=True).stdout
    libraries = eval(out)
    assert len(libraries) >= 2, libraries          # numpy's and scipy's OpenBLAS
    assert all(threads == 1 for _, threads in libraries), libraries
