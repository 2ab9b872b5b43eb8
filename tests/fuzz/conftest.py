"""Shared fuzzing settings: 10 000 inputs per parser in CI, more in ``make fuzz``.

``MECANAV_FUZZ_EXAMPLES`` sets the number of generated inputs per test
(``make fuzz`` sets 200 000). Every test is also bounded in wall time, so a
hang fails instead of stalling the suite.

CI draws the same inputs on every run (``derandomize``), so it fails on a
regression, not on the day its dice find an old bug; ``make fuzz`` sets
``MECANAV_FUZZ_EXAMPLES`` and then searches new inputs each run. A bug it
finds gets its input added to the seeds or a unit test of its own.
"""

from __future__ import annotations

import os
import random

from hypothesis import HealthCheck, settings
from hypothesis import strategies as st

SEARCH = "MECANAV_FUZZ_EXAMPLES" in os.environ
EXAMPLES = int(os.environ.get("MECANAV_FUZZ_EXAMPLES", "10000"))
# Generous: a hang is what it catches, on a machine shared with others.
TIMEOUT_S = max(900, EXAMPLES // 10)

FUZZ = settings(
    max_examples=EXAMPLES,
    deadline=None,
    database=None,
    derandomize=not SEARCH,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)


def mutate(seed: bytes, rng: random.Random) -> bytes:
    """``seed`` with a few bytes changed, cut, inserted or repeated."""
    data = bytearray(seed)
    for _ in range(rng.randint(0, 4)):
        if not data:
            break
        at = rng.randrange(len(data))
        match rng.randrange(4):
            case 0:
                data[at] = rng.randrange(256)
            case 1:
                del data[at : at + rng.randint(1, 8)]
            case 2:
                data[at:at] = rng.randbytes(rng.randint(1, 8))
            case 3:
                data[at:at] = data[at : at + rng.randint(1, 16)]
    return bytes(data[: rng.randint(0, len(data))] if rng.random() < 0.1 else data)


def generate(seeds: list[bytes], rng: random.Random, max_noise: int = 512) -> bytes:
    """Noise (a quarter of the time, or always without seeds), else a seed
    mutated: mutations of valid inputs reach past the first checks."""
    if not seeds or rng.random() < 0.25:
        return rng.randbytes(rng.randint(0, max_noise))
    return mutate(rng.choice(seeds), rng)


RNGS = st.integers(0, 2**64 - 1).map(random.Random)
"""One draw per example, a seeded RNG does the rest: hypothesis's overhead
per example is then the least it can be, and a failure prints its seed."""


def mutated(seeds: list[bytes], max_noise: int = 512) -> st.SearchStrategy[bytes]:
    return RNGS.map(lambda rng: generate(seeds, rng, max_noise))


def chunks(data: bytes, rng: random.Random) -> list[bytes]:
    """``data`` split at up to six random places, as serial reads give it."""
    points = sorted(rng.randint(0, len(data)) for _ in range(rng.randint(0, 6)))
    edges = [0, *points, len(data)]
    return [data[a:b] for a, b in zip(edges, edges[1:], strict=False)]
