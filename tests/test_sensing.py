"""The C sensing/actuation model (runtime/c/pvfc_io.c) against independent numpy references."""
from __future__ import annotations

import ctypes
import math
import re
from pathlib import Path

import numpy as np
import pytest

from pvfc.runtime.sensing import (
    MAX_DELAY,
    MAX_NQ,
    MAX_NT,
    Actuation,
    IoModel,
    PvfcIo,
    Sensing,
    c_sources,
    io_library,
    load_io_library,
)

H = 1e-3


@pytest.fixture(scope="module")
def lib(tmp_path_factory) -> Path:
    return io_library(tmp_path_factory.mktemp("pvfc_io"))


def run_sense(model: IoModel, X: np.ndarray) -> np.ndarray:
    Y = np.empty_like(X)
    for k in range(len(X)):
        model.sense(X[k], Y[k])
    return Y


def run_actuate(model: IoModel, T: np.ndarray) -> np.ndarray:
    out = np.empty_like(T)
    for k in range(len(T)):
        model.actuate(T[k], out[k])
    return out


def c_round(x: np.ndarray) -> np.ndarray:
    """C99 round(): half away from zero (np.round rounds half to even)."""
    return np.copysign(np.floor(np.abs(x) + 0.5), x)


def trajectory(n: int, nq: int) -> np.ndarray:
    """Rows [q; dq] of smooth sines, q_j = sin(w_j t + phi_j) / w_j (so |dq| <= 1, |ddq| <= w_j)."""
    t = H * np.arange(n)[:, None]
    w, phi = np.linspace(1.0, 2.0, nq), np.linspace(0.0, 1.0, nq)
    return np.hstack([np.sin(w * t + phi) / w, np.cos(w * t + phi)])


# --- pure numpy references ---------------------------------------------------------------------------

def ref_sense_quantised(X: np.ndarray, nq: int, counts: float, bandwidth: float) -> np.ndarray:
    D = 2 * np.pi / counts
    p = np.exp(-2 * np.pi * bandwidth * H)
    alpha, beta = 1 - p**2, (1 - p) ** 2
    Y = np.empty_like(X)
    Y[:, :nq] = D * c_round(X[:, :nq] / D)
    q_est, dq_est = Y[0, :nq].copy(), X[0, nq:].copy()
    Y[0, nq:] = dq_est
    for k in range(1, len(X)):
        q_p = q_est + H * dq_est
        r = Y[k, :nq] - q_p
        q_est = q_p + alpha * r
        dq_est = dq_est + beta / H * r
        Y[k, nq:] = dq_est
    return Y


def ref_actuate(T: np.ndarray, delay: int, lag: float) -> np.ndarray:
    delayed = T[np.maximum(np.arange(len(T)) - delay, 0)]
    if lag == 0:
        return delayed
    a = 1 - np.exp(-H / lag)
    out, state = np.empty_like(T), delayed[0].copy()
    for k in range(len(T)):
        state = state + a * (delayed[k] - state)
        out[k] = state
    return out


MASK = (1 << 64) - 1


class RefNormals:
    """splitmix64 -> xoshiro256** -> Box-Muller, as specified for pvfc_io, in plain Python integers."""

    def __init__(self, seed: int):
        self.s, sm = [], seed
        for _ in range(4):
            sm = (sm + 0x9E3779B97F4A7C15) & MASK
            z = sm
            z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & MASK
            z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & MASK
            self.s.append(z ^ (z >> 31))
        self.spare: float | None = None

    def _next(self) -> int:
        rotl = lambda x, k: ((x << k) | (x >> (64 - k))) & MASK  # noqa: E731
        s = self.s
        result = (rotl((s[1] * 5) & MASK, 7) * 9) & MASK
        t = (s[1] << 17) & MASK
        s[2] ^= s[0]; s[3] ^= s[1]; s[1] ^= s[2]; s[0] ^= s[3]; s[2] ^= t  # noqa: E702
        s[3] = rotl(s[3], 45)
        return result

    def __call__(self) -> float:
        if self.spare is not None:
            z, self.spare = self.spare, None
            return z
        r = math.sqrt(-2 * math.log(1 - (self._next() >> 11) * 2.0**-53))
        u = 2 * math.pi * ((self._next() >> 11) * 2.0**-53)
        self.spare = r * math.sin(u)
        return r * math.cos(u)


def velocity_error_bound(X: np.ndarray, nq: int, counts: float, bandwidth: float) -> float:
    """Worst-case |dq_est - dq| of the noise-free quantised filter on trajectory X.

    With e_q = q_est - q_k, e_v = dq_est - dq_k and the quantisation error n_k (|n_k| <= D/2), the filter is
        r = w_k + n_k - e_q - h e_v,  e_q <- n_k - (1 - alpha) r,  e_v <- e_v - u_k + (beta/h) r,
    with w_k = q_k - q_{k-1} - h dq_{k-1}, u_k = dq_k - dq_{k-1}, started at e_q = n_0, e_v = 0. This is
    linear and time invariant, so |e_v| <= sum over inputs of (l1 norm of its impulse response) x (max |input|),
    plus the start-up term |response to e_q(0) = 1| x D/2.
    """
    p = np.exp(-2 * np.pi * bandwidth * H)
    alpha, beta_h = 1 - p**2, (1 - p) ** 2 / H
    # columns: impulse in w, u, n at k = 1, and the initial condition e_q(0) = 1
    e_q, e_v = np.array([0.0, 0.0, 0.0, 1.0]), np.zeros(4)
    w, u, n = np.eye(4)[:3]
    l1, start_peak = np.zeros(4), 0.0
    for k in range(20000):  # p**k k decays far below 1e-16 well before this
        first = k == 0
        r = (w + n) * first - e_q - H * e_v
        e_q = n * first - (1 - alpha) * r
        e_v = e_v - u * first + beta_h * r
        l1 += np.abs(e_v)
        start_peak = max(start_peak, abs(e_v[3]))
    q, dq = X[:, :nq], X[:, nq:]
    w_max = np.max(np.abs(q[1:] - q[:-1] - H * dq[:-1]))
    u_max = np.max(np.abs(dq[1:] - dq[:-1]))
    half_step = np.pi / counts
    return l1[0] * w_max + l1[1] * u_max + (l1[2] + start_peak) * half_step + 1e-12


# --- the model against the references ----------------------------------------------------------------

def test_header_limits_match_python():
    header = c_sources()["pvfc_io.h"]
    limits = {m[0]: int(m[1]) for m in re.findall(r"#define PVFC_IO_MAX_(\w+) (\d+)", header)}
    assert limits == {"NQ": MAX_NQ, "NT": MAX_NT, "DELAY": MAX_DELAY}


def test_library_is_cached(lib, tmp_path_factory):
    assert re.fullmatch(r"libpvfc_io_[0-9a-f]{20}\.so", lib.name)
    assert io_library(lib.parent.parent) == lib  # the cache entry is a directory of its own


def test_everything_off_is_a_bit_exact_copy(lib):
    assert Sensing().ideal and Actuation().ideal
    assert not Sensing(delay=1).ideal and not Sensing(counts_per_rev=1024).ideal
    assert not Actuation(lag=0.01).ideal and not Actuation(sigma_T=0.1).ideal
    rng = np.random.default_rng(0)
    model = IoModel(lib, 3, 5, H, Sensing(), Actuation(), seed=7)
    specials = np.array([-0.0, 5e-324, -1e300, np.pi, np.inf, -np.inf])
    X = np.vstack([rng.normal(size=(200, 6)) * 10.0 ** rng.integers(-300, 300, size=(200, 6)), specials])
    T = np.vstack([rng.normal(size=(200, 5)) * 1e3, specials[:5]])
    assert np.array_equal(run_sense(model, X).view(np.uint64), X.view(np.uint64))
    assert np.array_equal(run_actuate(model, T).view(np.uint64), T.view(np.uint64))


def test_quantised_alpha_beta_matches_reference_and_tracks(lib):
    nq, counts, bandwidth = 3, 2.0**16, 20.0
    X = trajectory(2000, nq)
    model = IoModel(lib, nq, 2, H, Sensing(counts_per_rev=counts, velocity_bandwidth=bandwidth), Actuation(), 1)
    Y = run_sense(model, X)
    np.testing.assert_allclose(Y, ref_sense_quantised(X, nq, counts, bandwidth), rtol=0, atol=1e-12)
    D = 2 * np.pi / counts
    steps = Y[:, :nq] / D
    assert np.allclose(steps, np.round(steps), rtol=0, atol=1e-6)  # on the encoder grid ...
    assert np.max(np.abs(Y[:, :nq] - X[:, :nq])) <= D / 2 + 1e-15  # ... at the nearest count
    assert np.array_equal(Y[0, nq:], X[0, nq:])  # starts converged
    bound = velocity_error_bound(X, nq, counts, bandwidth)
    error = np.max(np.abs(Y[:, nq:] - X[:, nq:]))
    assert bound < 0.05  # the bound itself says the estimate is useful: 5 % of |dq|max = 1
    assert error <= bound
    assert error > 0.05 * bound  # and it is not vacuous


def test_quantisation_rounds_half_away_from_zero(lib):
    counts = 8.0
    D = 2 * np.pi / counts
    q = np.array([0.49, 0.51, -0.49, -0.51, 2.5, -2.5, 3.0]) * D
    X = np.concatenate([q, np.zeros(7)])
    Y = np.empty_like(X)
    IoModel(lib, 7, 1, H, Sensing(counts_per_rev=counts), Actuation(), 0).sense(X, Y)
    np.testing.assert_allclose(Y[:7] / D, [0, 1, 0, -1, 3, -3, 3], atol=1e-12)


@pytest.mark.parametrize("delay", [0, 1, 3])
def test_delay_queue(lib, delay):
    T = np.random.default_rng(delay).normal(size=(40, 4))
    model = IoModel(lib, 1, 4, H, Sensing(delay=delay), Actuation(), 0)
    out = run_actuate(model, T)
    expected = np.vstack([np.repeat(T[:1], delay, axis=0), T[:len(T) - delay]])  # written out, not indexed
    assert np.array_equal(out, expected)
    assert np.array_equal(out, ref_actuate(T, delay, 0.0))
    model.reset()
    assert np.array_equal(run_actuate(model, T), out)  # reset restarts the queue


def test_lag_is_the_exact_discretisation(lib):
    tau = 0.02
    step = np.vstack([np.zeros((1, 2)), np.ones((300, 2)) * [1.0, -3.0]])
    out = run_actuate(IoModel(lib, 1, 2, H, Sensing(), Actuation(lag=tau), 0), step)
    k = np.arange(len(step))[:, None]
    analytic = (1 - np.exp(-k * H / tau)) * [1.0, -3.0]  # continuous step response at the period's end
    np.testing.assert_allclose(out, analytic, rtol=0, atol=1e-12)
    T = np.random.default_rng(3).normal(size=(500, 3)) * 50
    out = run_actuate(IoModel(lib, 1, 3, H, Sensing(delay=2), Actuation(lag=tau), 0), T)
    np.testing.assert_allclose(out, ref_actuate(T, 2, tau), rtol=0, atol=1e-12)


def test_noise_statistics(lib):
    n, nq, nt = 20000, 2, 3
    sigma = {"q": 0.01, "dq": 0.2, "T": 1.5}
    model = IoModel(lib, nq, nt, H, Sensing(sigma_q=sigma["q"], sigma_dq=sigma["dq"]),
                    Actuation(sigma_T=sigma["T"]), seed=12345)
    X = trajectory(n, nq)
    T = np.random.default_rng(1).uniform(10, 100, size=(n, nt))
    noise = {"q": run_sense(model, X)[:, :nq] - X[:, :nq]}
    model.reset()
    noise["dq"] = run_sense(model, X)[:, nq:] - X[:, nq:]
    noise["T"] = run_actuate(model, T) - T
    for name, e in noise.items():
        s = sigma[name]
        assert np.all(np.abs(e.mean(axis=0)) < 4 * s / np.sqrt(n)), name
        assert np.all(np.abs(e.std(axis=0) / s - 1) < 0.03), name
    all_channels = np.hstack([noise["q"], noise["dq"], noise["T"]])
    corr = np.corrcoef(all_channels.T) - np.eye(all_channels.shape[1])
    assert np.max(np.abs(corr)) < 4 / np.sqrt(n)  # channels independent


def test_noise_stream_and_draw_order_match_the_specification(lib):
    nq, nt, seed = 2, 3, 2**64 - 5
    model = IoModel(lib, nq, nt, H, Sensing(sigma_q=0.5, sigma_dq=2.0), Actuation(sigma_T=3.0), seed)
    ref = RefNormals(seed)
    x, y, T, out = np.zeros(2 * nq), np.empty(2 * nq), np.zeros(nt), np.empty(nt)
    for _ in range(50):  # 7 normals per sample: the Box-Muller spare crosses calls
        model.sense(x, y)
        model.actuate(T, out)
        expected = [0.5 * ref() for _ in range(nq)] + [2.0 * ref() for _ in range(nq)]
        expected_T = [3.0 * ref() for _ in range(nt)]
        np.testing.assert_allclose(y, expected, rtol=1e-14, atol=0)
        np.testing.assert_allclose(out, expected_T, rtol=1e-14, atol=0)
    # a zero sigma draws nothing: only the dq and T normals come from the stream
    model = IoModel(lib, nq, nt, H, Sensing(sigma_dq=1.0), Actuation(sigma_T=1.0), 9)
    ref = RefNormals(9)
    model.sense(x, y)
    model.actuate(T, out)
    np.testing.assert_allclose(np.concatenate([y[nq:], out]), [ref() for _ in range(nq + nt)], rtol=1e-14)
    assert np.array_equal(y[:nq], x[:nq])


def test_seeds(lib):
    X, T = trajectory(100, 2), np.ones((100, 3))

    def noise(seed: int) -> np.ndarray:
        model = IoModel(lib, 2, 3, H, Sensing(sigma_q=0.1, sigma_dq=0.1), Actuation(sigma_T=0.1), seed)
        return np.hstack([run_sense(model, X), run_actuate(model, T)])

    assert np.array_equal(noise(42), noise(42))
    assert not np.any(noise(42) == noise(43))
    model = IoModel(lib, 2, 3, H, Sensing(sigma_q=0.1), Actuation(), 42)
    first = run_sense(model, X)
    model.reset()
    assert np.array_equal(run_sense(model, X), first)


# --- configuration checks ----------------------------------------------------------------------------

@pytest.mark.parametrize("bad, field", [
    (Sensing(counts_per_rev=-1.0), "counts_per_rev"),
    (Sensing(counts_per_rev=math.inf), "counts_per_rev"),
    (Sensing(sigma_q=-0.1), "sigma_q"),
    (Sensing(sigma_q=math.nan), "sigma_q"),
    (Sensing(sigma_dq=-1e-9), "sigma_dq"),
    (Sensing(counts_per_rev=4096, velocity_bandwidth=0.0), "velocity_bandwidth"),
    (Sensing(velocity_bandwidth=math.nan), "velocity_bandwidth"),
    (Sensing(delay=-1), "delay"),
    (Sensing(delay=MAX_DELAY + 1), "delay"),
    (Sensing(delay=1.5), "delay"),  # type: ignore[arg-type]
    (Actuation(sigma_T=-1.0), "sigma_T"),
    (Actuation(lag=-0.01), "lag"),
    (Actuation(lag=math.inf), "lag"),
])
def test_check_rejects(bad, field):
    value = getattr(bad, field)
    with pytest.raises(ValueError, match=re.escape(field)) as info:
        bad.check("bench")
    assert repr(value) in str(info.value) and "bench" in str(info.value)


def test_check_accepts_edges():
    Sensing(counts_per_rev=0.0, velocity_bandwidth=0.0, delay=MAX_DELAY).check("x")  # bandwidth unused
    Sensing(counts_per_rev=1.0, sigma_q=1e-3, sigma_dq=1e-3, velocity_bandwidth=1e-3).check("x")
    Actuation(sigma_T=0.0, lag=0.0).check("x")


GOOD = dict(nq=2, nt=3, h=H, counts_per_rev=4096.0, velocity_bandwidth=50.0, sigma_q=0.0, sigma_dq=0.0,
            delay=1, sigma_T=0.0, tension_lag=0.01, seed=1)


@pytest.mark.parametrize("change", [
    {"nq": 0}, {"nq": MAX_NQ + 1}, {"nt": 0}, {"nt": MAX_NT + 1},
    {"h": 0.0}, {"h": -1e-3}, {"h": math.nan}, {"h": math.inf},
    {"counts_per_rev": -1.0}, {"counts_per_rev": math.inf},
    {"velocity_bandwidth": 0.0}, {"velocity_bandwidth": -5.0}, {"velocity_bandwidth": math.nan},
    {"sigma_q": -1.0}, {"sigma_dq": math.nan}, {"sigma_T": -1.0}, {"sigma_T": math.inf},
    {"delay": -1}, {"delay": MAX_DELAY + 1},
    {"tension_lag": -1.0}, {"tension_lag": math.nan},
])
def test_reset_rejects(lib, change):
    c_lib = load_io_library(lib)
    io = PvfcIo(**GOOD)
    assert c_lib.pvfc_io_reset(ctypes.byref(io)) == 0
    io = PvfcIo(**{**GOOD, **change})
    assert c_lib.pvfc_io_reset(ctypes.byref(io)) != 0


def test_reset_rejects_null_and_model_reports_it(lib):
    assert load_io_library(lib).pvfc_io_reset(None) != 0
    with pytest.raises(ValueError, match="nq=0"):
        IoModel(lib, 0, 3, H, Sensing(), Actuation(), 0)
    with pytest.raises(ValueError, match="h=-0.001"):
        IoModel(lib, 1, 1, -H, Sensing(), Actuation(), 0)


def test_wrapper_checks_arrays(lib):
    model = IoModel(lib, 2, 3, H, Sensing(), Actuation(), 0)
    with pytest.raises(ValueError, match="x_meas"):
        model.sense(np.zeros(4), np.zeros(3))
    with pytest.raises(ValueError, match="T_cmd"):
        model.actuate(np.zeros(3, dtype=np.float32), np.zeros(3))
    assert ctypes.cast(model.sense_fn, ctypes.c_void_p).value and model.struct_address == ctypes.addressof(model.io)
