"""The arithmetic behind the bench's GFLOP/s: the matmul FLOPs of one DDPG gradient step
(from the networks' widths and the batch), and what NumPy's float32 matmuls reach on
this machine, the reference the graph engine's update is held against."""

from __future__ import annotations

import time


def update_flops(obs_dim: int, act_dim: int, cfg: dict) -> int:
    """Matmul FLOPs of one DDPG gradient step of a run config: the search's cost model's
    count (reproduce.search.eta.cost.update_flops), the one home of the formula."""
    from reproduce.search.eta.cost import update_flops as count

    return count(obs_dim, act_dim, cfg["critic_layers"], cfg["actor_layers"], cfg["batch_size"])


def numpy_matmul_gflops(n: int = 1024, repeats: int = 5) -> float:
    """Best-of GFLOP/s of an n x n float32 matmul in NumPy (BLAS, all its threads)."""
    import numpy as np

    a = np.random.default_rng(0).standard_normal((n, n)).astype(np.float32)
    b = a.T.copy()
    a @ b
    best = min(timed(lambda: a @ b) for _ in range(repeats))
    return 2 * n ** 3 / best / 1e9


def numpy_layer_gflops(batch: int = 160, fan_in: int = 64, fan_out: int = 128, calls: int = 2000) -> float:
    """GFLOP/s of NumPy float32 matmuls of one Dense layer's shape ([batch, fan_in] @
    [fan_in, fan_out]), the size the ddpg-gwo-paper networks multiply."""
    import numpy as np

    rng = np.random.default_rng(0)
    x = rng.standard_normal((batch, fan_in)).astype(np.float32)
    w = rng.standard_normal((fan_in, fan_out)).astype(np.float32)

    def run():
        for _ in range(calls):
            x @ w
    run()
    best = min(timed(run) for _ in range(3))
    return 2 * batch * fan_in * fan_out * calls / best / 1e9


def timed(fn) -> float:
    """Seconds `fn()` takes."""
    start = time.perf_counter()
    fn()
    return time.perf_counter() - start
