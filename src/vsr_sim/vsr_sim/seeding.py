"""One run seed, many independent random streams.

Every random choice of a run draws from a generator keyed by (run seed, generation,
robot, purpose, ...). The key, not the order of evaluation or the process that does it,
decides the numbers, so a run repeats bit for bit on one core or on a hundred.
"""
import zlib

import numpy as np


def stream(run_seed: int, *key: int | str) -> np.random.Generator:
    """The generator of one purpose; string parts of the key are named purposes."""
    if isinstance(run_seed, bool) or not isinstance(run_seed, (int, np.integer)) or run_seed < 0:
        raise ValueError(f"run seed must be a non-negative integer, got {run_seed!r}")
    spawn_key = tuple(zlib.crc32(k.encode()) if isinstance(k, str) else int(k) for k in key)
    return np.random.default_rng(np.random.SeedSequence(int(run_seed), spawn_key=spawn_key))

