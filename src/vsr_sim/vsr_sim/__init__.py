"""Evolution Gym side of the VSR system: bodies as the simulator sees them, the modular brain, the four tasks, episodes.

Every process of ours runs BLAS on one thread. Parallelism comes from processes (a worker
per core); OpenBLAS's threads on our small matrices mostly spin (4 times the CPU of a BO
suggestion here), and they split sums, so q and BO suggestions would depend on the core
count of the host that computed them. The variable reaches BLAS libraries loaded later
(scipy's), threadpoolctl the ones loaded already (numpy's).
"""
import os

os.environ["OPENBLAS_NUM_THREADS"] = "1"
from threadpoolctl import threadpool_limits  # noqa: E402

threadpool_limits(1, user_api="blas")
