"""The host's speed, measured with a fixed workload, so that timings taken on different days compare.

The machines this project runs on are all "2 cores", but not all equally fast: the same code's
protocol analysis took 0.94-0.98 s on one day's host and 0.23 s on another's. Every benchmark that
reports a time against a target records :func:`host_speed` beside it; a time divided by the
reference figures is what to compare across hosts.

Two figures, each the best of ``repeats`` runs (seconds):

- ``python_loop_s``: ``sum(range(10**7))`` as a Python ``for`` loop, the interpreter's speed
  (the engine's per-iterate bookkeeping is Python);
- ``sparse_lu_s``: SuperLU factorisation (scipy ``splu``, natural order) of the 5-point Laplacian on a
  100 x 100 grid, the sparse linear algebra's speed.
"""

from __future__ import annotations

import os
import time


def _python_loop() -> float:
    t0 = time.perf_counter()
    s = 0
    for i in range(10 ** 7):
        s += i
    return time.perf_counter() - t0


def _sparse_lu() -> float:
    import scipy.sparse as sps
    from scipy.sparse.linalg import splu

    n = 100
    one = sps.diags([-1.0, 2.0, -1.0], [-1, 0, 1], shape=(n, n))
    eye = sps.identity(n)
    A = (sps.kron(one, eye) + sps.kron(eye, one)).tocsc()
    t0 = time.perf_counter()
    splu(A, permc_spec="NATURAL")
    return time.perf_counter() - t0


def host_speed(repeats: int = 3) -> dict:
    """``{"python_loop_s", "sparse_lu_s", "load_average"}``: the fixed workloads' best times and the
    load average when they ran (a busy machine makes every figure slower)."""
    return {"python_loop_s": min(_python_loop() for _ in range(repeats)),
            "sparse_lu_s": min(_sparse_lu() for _ in range(repeats)),
            "load_average": os.getloadavg()}


if __name__ == "__main__":
    print(host_speed())
