"""Sensing/actuation model of the verification bench: encoder quantisation, an alpha-beta velocity
estimator, measurement noise, a computation delay, actuator lag and tension noise.

The hot loop is C (runtime/c/pvfc_io.c, semantics in pvfc_io.h); this module holds the configuration
dataclasses, builds the library and wraps one model instance through ctypes.
"""
from __future__ import annotations

import ctypes
import math
from dataclasses import dataclass
from importlib.resources import files
from pathlib import Path

import numpy as np

from pvfc.codegen.cbuild import BuildOptions, compile_shared
from pvfc.runtime.build import _atomic_build, build_key

# mirror pvfc_io.h
MAX_NQ, MAX_NT, MAX_DELAY = 8, 64, 8
C_SOURCES = ("pvfc_io.h", "pvfc_io.c")


def _check_nonnegative(where: str, name: str, value: object) -> None:
    try:
        x = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        x = math.nan
    if isinstance(value, bool) or not math.isfinite(x) or x < 0:
        raise ValueError(f"{where}: {name} must be a finite number >= 0, got {value!r}")


@dataclass(frozen=True)
class Sensing:
    counts_per_rev: float = 0.0      # encoder counts per revolution; 0: no quantisation
    sigma_q: float = 0.0             # [rad] white noise on q
    sigma_dq: float = 0.0            # [rad/s] white noise on dq
    velocity_bandwidth: float = 50.0  # [Hz] alpha-beta estimator, used only when quantised
    delay: int = 0                   # computation delay [periods]

    @property
    def ideal(self) -> bool:
        return self.counts_per_rev == 0 and self.sigma_q == 0 and self.sigma_dq == 0 and self.delay == 0

    def check(self, where: str) -> None:
        for name in ("counts_per_rev", "sigma_q", "sigma_dq"):
            _check_nonnegative(where, name, getattr(self, name))
        bw = self.velocity_bandwidth
        _check_nonnegative(where, "velocity_bandwidth", bw)
        if self.counts_per_rev > 0 and not bw > 0:
            raise ValueError(f"{where}: velocity_bandwidth must be > 0 with a quantising encoder "
                             f"(counts_per_rev={self.counts_per_rev!r}), got {bw!r}")
        d = self.delay
        if isinstance(d, bool) or not isinstance(d, (int, np.integer)) or not 0 <= d <= MAX_DELAY:
            raise ValueError(f"{where}: delay must be an integer in 0..{MAX_DELAY}, got {d!r}")


@dataclass(frozen=True)
class Actuation:
    sigma_T: float = 0.0  # [N] white tension noise
    lag: float = 0.0      # [s] first-order actuator time constant; 0: none

    @property
    def ideal(self) -> bool:
        return self.sigma_T == 0 and self.lag == 0

    def check(self, where: str) -> None:
        _check_nonnegative(where, "sigma_T", self.sigma_T)
        _check_nonnegative(where, "lag", self.lag)


class PvfcIo(ctypes.Structure):
    """ctypes mirror of pvfc_io (field for field, native alignment as in C)."""
    _fields_ = [
        ("nq", ctypes.c_int), ("nt", ctypes.c_int),
        ("h", ctypes.c_double), ("counts_per_rev", ctypes.c_double), ("velocity_bandwidth", ctypes.c_double),
        ("sigma_q", ctypes.c_double), ("sigma_dq", ctypes.c_double),
        ("delay", ctypes.c_int),
        ("sigma_T", ctypes.c_double), ("tension_lag", ctypes.c_double),
        ("seed", ctypes.c_ulonglong),
        ("rng", ctypes.c_uint64 * 4),
        ("spare", ctypes.c_double), ("has_spare", ctypes.c_int),
        ("sensed", ctypes.c_int), ("actuated", ctypes.c_int), ("head", ctypes.c_int),
        ("step", ctypes.c_double), ("alpha", ctypes.c_double), ("beta_h", ctypes.c_double),
        ("lag_gain", ctypes.c_double),
        ("q_est", ctypes.c_double * MAX_NQ), ("dq_est", ctypes.c_double * MAX_NQ),
        ("queue", (ctypes.c_double * MAX_NT) * MAX_DELAY),
        ("T_act", ctypes.c_double * MAX_NT),
    ]


def c_sources() -> dict[str, str]:
    """The C files of the model, by name (read through the package, so installed copies work too)."""
    root = files("pvfc.runtime") / "c"
    return {name: (root / name).read_text() for name in C_SOURCES}


def io_library(build_dir: Path, cc: str = "cc") -> Path:
    """libpvfc_io_<key>.so in the build cache, built unless present."""
    sources = c_sources()
    options = BuildOptions(cc=cc)
    name = f"libpvfc_io_{build_key(sources, options)}.so"

    def make(tmp: Path) -> Path:
        for file, text in sources.items():
            (tmp / file).write_text(text)
        return compile_shared(["pvfc_io.c"], tmp / name, tmp, "pvfc_io", options)

    return _atomic_build(build_dir, name, make)


def load_io_library(library: Path) -> ctypes.CDLL:
    """The library with argument types declared (arrays are passed as raw addresses)."""
    lib = ctypes.CDLL(str(library))
    lib.pvfc_io_reset.argtypes = [ctypes.POINTER(PvfcIo)]
    lib.pvfc_io_reset.restype = ctypes.c_int
    for fn in (lib.pvfc_io_sense, lib.pvfc_io_actuate):
        fn.argtypes = [ctypes.POINTER(PvfcIo), ctypes.c_void_p, ctypes.c_void_p]
        fn.restype = None
    return lib


def _address(a: np.ndarray, n: int, what: str, output: bool = False) -> int:
    # the C side trusts the length, so the wrapper checks it
    if not (isinstance(a, np.ndarray) and a.dtype == np.float64 and a.shape == (n,)
            and a.flags.c_contiguous and (a.flags.writeable or not output)):
        raise ValueError(f"{what} must be a contiguous{' writable' if output else ''} float64 array "
                         f"of shape ({n},)")
    return a.ctypes.data


class IoModel:
    """One sensing/actuation instance. For a C loop: `sense_fn`/`actuate_fn` are the ctypes function
    pointers (ctypes.cast(fn, ctypes.c_void_p).value for the address) and `struct_address` the pvfc_io*."""

    def __init__(self, library: Path, nq: int, nt: int, h: float, sensing: Sensing, actuation: Actuation,
                 seed: int):
        sensing.check("sensing")
        actuation.check("actuation")
        if not 0 <= seed < 2**64:
            raise ValueError(f"seed must be in 0..2**64-1, got {seed!r}")
        self.nq, self.nt, self.h = nq, nt, h
        self.sensing, self.actuation = sensing, actuation
        self.lib = load_io_library(library)
        self.io = PvfcIo(nq=nq, nt=nt, h=h, counts_per_rev=sensing.counts_per_rev,
                         velocity_bandwidth=sensing.velocity_bandwidth, sigma_q=sensing.sigma_q,
                         sigma_dq=sensing.sigma_dq, delay=int(sensing.delay), sigma_T=actuation.sigma_T,
                         tension_lag=actuation.lag, seed=seed)
        self.sense_fn = self.lib.pvfc_io_sense
        self.actuate_fn = self.lib.pvfc_io_actuate
        self.struct_address = ctypes.addressof(self.io)
        self.reset()

    def reset(self) -> None:
        """Restart the noise stream, the velocity filter and the command queue."""
        rc = self.lib.pvfc_io_reset(ctypes.byref(self.io))
        if rc != 0:
            raise ValueError(f"pvfc_io_reset rejected the configuration (code {rc}): "
                             f"nq={self.nq}, nt={self.nt}, h={self.h!r}")

    def sense(self, x_true: np.ndarray, x_meas: np.ndarray) -> None:
        n = 2 * self.nq
        self.sense_fn(ctypes.byref(self.io), _address(x_true, n, "x_true"), _address(x_meas, n, "x_meas", True))

    def actuate(self, T_cmd: np.ndarray, T_applied: np.ndarray) -> None:
        n = self.nt
        self.actuate_fn(ctypes.byref(self.io), _address(T_cmd, n, "T_cmd"),
                        _address(T_applied, n, "T_applied", True))
