"""Counter-based random numbers and coupled Brownian increments for the motile transport (MODEL.md §11).

Randomness
----------
Every random number is a pure function of (seed, parameter-set index,
realisation, bacterium) - the *task key* - and of a (stream, counter) pair, so a
result never depends on the thread count, the batch split, the executor or a
resume.  The hash is SplitMix64's finaliser (Steele, Lea & Flood 2014, the
``splitmix64`` mixer of Vigna's xoshiro reference code) applied in a chain:

    key  = mix(mix(mix(mix(seed + φ) + φ·(set + 1)) + φ·(realisation + 1)) + φ·(bacterium + 1))
    u64  = mix(mix(key + φ·(stream + 1)) + φ·(counter + 1))

with φ = 0x9E3779B97F4A7C15 (the golden-ratio increment of SplitMix64).  A
uniform in (0, 1) takes the top 53 bits; a standard normal is Box–Muller from
two uniforms (counters 2c and 2c + 1).

Coupled Brownian increments
---------------------------
The Heun step is h = Δ / 2^L (Δ = ``motility.time_step``, L the refinement
level).  The increment of step k is built from the level-0 increment over the
Δ-interval containing it by L Brownian-bridge halvings: an increment D over an
interval of length τ splits into D/2 ± √(τ/4) Z, with Z keyed by the level and
the interval index.  So the path at level L + 1 refines the path at level L
exactly (the same Brownian motion, sampled twice as finely): halving the step
in the step-size check compares two discretisations of the *same* noise, and
the observed weak order is measured on coupled paths.  Within a step,
pieces cut by turning events, exits or the horizon take Brownian-bridge
points of the step's increment (:func:`bridge_piece`).
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_M1 = np.uint64(0xBF58476D1CE4E5B9)
_M2 = np.uint64(0x94D049BB133111EB)
_S30 = np.uint64(30)
_S27 = np.uint64(27)
_S31 = np.uint64(31)
_S11 = np.uint64(11)
_ONE = np.uint64(1)
_TWO = np.uint64(2)
_INV53 = 1.0 / 9007199254740992.0  # 2^-53

# streams (each with its own counter space)
STREAM_EVENT_TIME = 1  # counter: event number
STREAM_EVENT_TURN = 2  # counter: event number
STREAM_INITIAL = 3  # counter 0: initial heading
STREAM_BRIDGE_PIECE = 4  # counter: (step << 8) | piece, times 3 components
STREAM_W0 = 16  # + component: level-0 increments, counter: interval index
STREAM_LEVEL = 32  # + 3 · level + component: bridge halvings, counter: interval index


@nb.njit(cache=True)
def mix64(z):
    """SplitMix64 finaliser (a bijection of uint64)."""
    z = np.uint64(z)
    z = (z ^ (z >> _S30)) * _M1
    z = (z ^ (z >> _S27)) * _M2
    return z ^ (z >> _S31)


@nb.njit(cache=True)
def task_key(seed, set_index, realisation, bacterium):
    """The 64-bit key of one (seed, parameter set, realisation, bacterium)."""
    k = mix64(np.uint64(seed) + GOLDEN)
    k = mix64(k + GOLDEN * (np.uint64(set_index) + _ONE))
    k = mix64(k + GOLDEN * (np.uint64(realisation) + _ONE))
    return mix64(k + GOLDEN * (np.uint64(bacterium) + _ONE))


@nb.njit(cache=True)
def draw_u64(key, stream, counter):
    h = mix64(np.uint64(key) + GOLDEN * (np.uint64(stream) + _ONE))
    return mix64(h + GOLDEN * (np.uint64(counter) + _ONE))


@nb.njit(cache=True)
def uniform(key, stream, counter):
    """Uniform in the open interval (0, 1)."""
    return ((draw_u64(key, stream, counter) >> _S11) + 0.5) * _INV53


@nb.njit(cache=True)
def normal(key, stream, counter):
    """Standard normal (Box–Muller on counters 2c and 2c + 1)."""
    c = np.uint64(counter) * _TWO
    u1 = ((draw_u64(key, stream, c) >> _S11) + 0.5) * _INV53
    u2 = ((draw_u64(key, stream, c + _ONE) >> _S11) + 0.5) * _INV53
    return math.sqrt(-2.0 * math.log(u1)) * math.cos(2.0 * math.pi * u2)


@nb.njit(cache=True)
def brownian_increment(key, comp, k, level, dt0):
    """Standard Brownian increment (variance = step length) of step k at ``level`` (step dt0 / 2^level).

    ``comp`` (0, 1, 2) selects the independent component (x, y, heading); k and level are int64.
    """
    K = k >> level
    D = math.sqrt(dt0) * normal(key, STREAM_W0 + comp, np.uint64(K))
    tau = dt0
    for j in range(1, level + 1):
        parent = k >> (level - j + 1)
        child = (k >> (level - j)) & 1
        z = normal(key, STREAM_LEVEL + 3 * j + comp, np.uint64(parent))
        half = math.sqrt(0.25 * tau) * z
        D = 0.5 * D + half if child == 0 else 0.5 * D - half
        tau *= 0.5
    return D


@nb.njit(cache=True)
def bridge_piece(key, comp, counter, R, r, ell):
    """Increment over the next ``ell`` of a Brownian bridge with remaining increment R over length r."""
    if ell >= r:
        return R
    return (ell / r) * R + math.sqrt(ell * (r - ell) / r) * normal(key, STREAM_BRIDGE_PIECE + comp, counter)


@nb.njit(cache=True)  # serial: a helper (parallel compiles take seconds)
def _uniform_many(keys, stream, counters, out):
    for j in range(keys.shape[0]):
        out[j] = uniform(keys[j], stream, counters[j])


@nb.njit(cache=True)  # serial: a helper (parallel compiles take seconds)
def _normal_many(keys, stream, counters, out):
    for j in range(keys.shape[0]):
        out[j] = normal(keys[j], stream, counters[j])


def uniforms(key: int, stream: int, counters) -> np.ndarray:
    """Uniforms for one key at the given counters (for tests and inspection)."""
    c = np.ascontiguousarray(counters, dtype=np.uint64)
    out = np.empty(len(c))
    _uniform_many(np.full(len(c), key, dtype=np.uint64), np.uint64(stream), c, out)
    return out


def normals(key: int, stream: int, counters) -> np.ndarray:
    """Standard normals for one key at the given counters (for tests and inspection)."""
    c = np.ascontiguousarray(counters, dtype=np.uint64)
    out = np.empty(len(c))
    _normal_many(np.full(len(c), key, dtype=np.uint64), np.uint64(stream), c, out)
    return out
