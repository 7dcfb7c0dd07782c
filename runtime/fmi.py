"""One FMI 2.0 or 3.0 Co-Simulation instance through fmpy: the one place pvfc touches fmpy's classes.

Set-up calls go through fmpy's public methods; the per-sample calls (set inputs, get outputs, do a
step) go straight to the FMU's exported C functions, looked up by name in fmpy's loaded library (`dll`),
with their prototypes declared here: the hot loop builds no Python lists, and runtime.cloop's C master
can call the same functions by address. A source-only FMU (no binary for this platform) is built first
with fmpy's CMake build.
"""
from __future__ import annotations

import ctypes
import shutil
import zipfile
from collections.abc import Callable
from pathlib import Path

_c_uint_p = ctypes.POINTER(ctypes.c_uint)
_c_double_p = ctypes.POINTER(ctypes.c_double)
_c_int_p = ctypes.POINTER(ctypes.c_int)
_c_bool_p = ctypes.POINTER(ctypes.c_bool)


class FmiError(RuntimeError):
    pass


def _prototype(fn, restype, *argtypes):
    fn.restype = restype
    fn.argtypes = list(argtypes)
    return fn


class FmuInstance:
    def __init__(self, fmu_path: Path, instance_name: str, required: list[str],
                 model_check: Callable[["FmuInstance"], None] | None = None):
        """`model_check(self)` runs on the model description, before anything is unzipped or loaded."""
        from fmpy import extract, read_model_description

        self.path = Path(fmu_path)
        if not self.path.is_file():
            raise FmiError(f"{self.path}: no such FMU file")
        try:
            md = read_model_description(str(self.path))
        except (OSError, zipfile.BadZipFile) as exc:  # not a zip, no modelDescription.xml in it
            raise FmiError(f"{self.path}: not a readable FMU: {exc}") from exc
        except Exception as exc:  # fmpy raises lxml's XMLSyntaxError for a malformed modelDescription.xml, its
            # ValidationError, KeyError, ValueError and plain Exception for an invalid one
            raise FmiError(f"{self.path}: not a readable FMU: its modelDescription.xml: "
                           f"{type(exc).__name__}: {exc}") from exc
        if md.coSimulation is None:
            raise FmiError(f"{self.path}: not a Co-Simulation FMU")
        self.version = 3 if str(md.fmiVersion).startswith("3") else 2
        self.model_name = md.modelName
        self.model_identifier = md.coSimulation.modelIdentifier
        self.causality = {v.name: v.causality for v in md.modelVariables}
        self.vr = {v.name: v.valueReference for v in md.modelVariables}
        self.types = {v.name: v.type for v in md.modelVariables}
        missing = [name for name in required if name not in self.vr]
        if missing:
            raise FmiError(f"{self.path}: modelDescription.xml lacks variable(s) {', '.join(missing)}")
        if model_check is not None:
            model_check(self)
        self._unzip = extract(str(self.path))
        self._live = False
        try:
            self._ensure_binary()
            self.fmu = self._instantiate(md, instance_name)
        except BaseException:
            shutil.rmtree(self._unzip, ignore_errors=True)
            raise
        self._live = True
        self.initialized = False  # set by the user after exit_initialization; terminate only then
        self.component = self.fmu.component
        self._bind(self.fmu.dll)

    # --- set-up -------------------------------------------------------------------------------------

    def _ensure_binary(self) -> None:
        import fmpy

        folder = fmpy.platform if self.version == 2 else fmpy.platform_tuple
        if (Path(self._unzip) / "binaries" / folder).is_dir():
            return
        if not (Path(self._unzip) / "sources").is_dir():
            raise FmiError(f"{self.path}: no binary for {folder} and no sources to build one")
        try:
            from fmpy.build import build_platform_binary

            build_platform_binary(self._unzip)
        except Exception as exc:  # CMake, the compiler or the FMU's sources: fmpy raises several kinds
            raise FmiError(f"{self.path}: source-only FMU; building its {folder} binary failed "
                           f"(needs cmake and a C compiler): {exc}") from exc

    def _instantiate(self, md, instance_name: str):
        if self.version == 2:
            from fmpy.fmi2 import FMU2Slave

            fmu = FMU2Slave(guid=md.guid, unzipDirectory=self._unzip, modelIdentifier=self.model_identifier,
                            instanceName=instance_name)
        else:
            from fmpy.fmi3 import FMU3Slave

            fmu = FMU3Slave(guid=md.instantiationToken, unzipDirectory=self._unzip,
                            modelIdentifier=self.model_identifier, instanceName=instance_name)
        fmu.instantiate()
        return fmu

    def _bind(self, dll: ctypes.CDLL) -> None:
        """Raw entry points, with the same Python signature for both versions:
        set_real(c, vr, n, values), get_real(c, vr, n, values), get_integer(c, vr, n, values) and
        do_step(c, t, h) -> status."""
        vp = ctypes.c_void_p
        if self.version == 2:
            self.set_real = _prototype(dll.fmi2SetReal, ctypes.c_int, vp, _c_uint_p, ctypes.c_size_t, _c_double_p)
            self.get_real = _prototype(dll.fmi2GetReal, ctypes.c_int, vp, _c_uint_p, ctypes.c_size_t, _c_double_p)
            self.get_integer = _prototype(dll.fmi2GetInteger, ctypes.c_int, vp, _c_uint_p, ctypes.c_size_t, _c_int_p)
            step = _prototype(dll.fmi2DoStep, ctypes.c_int, vp, ctypes.c_double, ctypes.c_double, ctypes.c_int)
            self.do_step = lambda c, t, h: step(c, t, h, 1)
            self.c_functions = {"set_real": dll.fmi2SetReal, "get_real": dll.fmi2GetReal,
                                "get_integer": dll.fmi2GetInteger, "do_step": dll.fmi2DoStep}
            return
        set64 = _prototype(dll.fmi3SetFloat64, ctypes.c_int, vp, _c_uint_p, ctypes.c_size_t, _c_double_p,
                           ctypes.c_size_t)
        get64 = _prototype(dll.fmi3GetFloat64, ctypes.c_int, vp, _c_uint_p, ctypes.c_size_t, _c_double_p,
                           ctypes.c_size_t)
        get32 = _prototype(dll.fmi3GetInt32, ctypes.c_int, vp, _c_uint_p, ctypes.c_size_t, _c_int_p, ctypes.c_size_t)
        step3 = _prototype(dll.fmi3DoStep, ctypes.c_int, vp, ctypes.c_double, ctypes.c_double, ctypes.c_bool,
                           _c_bool_p, _c_bool_p, _c_bool_p, _c_double_p)
        flags = [ctypes.c_bool() for _ in range(3)]
        last = ctypes.c_double()
        refs = [ctypes.byref(f) for f in flags] + [ctypes.byref(last)]
        self.set_real = lambda c, vr, n, values: set64(c, vr, n, values, n)
        self.get_real = lambda c, vr, n, values: get64(c, vr, n, values, n)
        self.get_integer = lambda c, vr, n, values: get32(c, vr, n, values, n)
        self.do_step = lambda c, t, h: step3(c, t, h, True, *refs)
        self.c_functions = {"set_real": dll.fmi3SetFloat64, "get_real": dll.fmi3GetFloat64,
                            "get_integer": dll.fmi3GetInt32, "do_step": dll.fmi3DoStep}

    def function_addresses(self) -> dict[str, int]:
        """Addresses of the raw entry points, for a C loop (it knows the version's prototypes)."""
        return {k: ctypes.cast(f, ctypes.c_void_p).value for k, f in self.c_functions.items()}

    def enter_initialization(self, start_time: float = 0.0) -> None:
        if self.version == 2:
            self.fmu.setupExperiment(startTime=start_time)
            self.fmu.enterInitializationMode()
        else:
            self.fmu.enterInitializationMode(startTime=start_time)

    def exit_initialization(self) -> None:
        self.fmu.exitInitializationMode()
        self.initialized = True

    # --- values -------------------------------------------------------------------------------------

    def refs(self, names: list[str]):
        return (ctypes.c_uint * len(names))(*[self.vr[n] for n in names])

    def check(self, what: str, status: int) -> None:
        if status > 1:  # worse than Warning
            raise FmiError(f"{self.path.name}: {what} returned FMI status {status}")

    def set_value(self, name: str, value: float) -> None:
        if name not in self.vr:
            raise FmiError(f"{self.path.name}: no variable {name!r} in modelDescription.xml")
        kind, vr = self.types[name], [self.vr[name]]
        if self.version == 3 and kind == "Enumeration":  # FMI 3 enumerations are Int64 values
            self.fmu.setInt64(vr, [int(round(value))])
        elif kind in ("Integer", "Enumeration", "Int32"):
            (self.fmu.setInteger if self.version == 2 else self.fmu.setInt32)(vr, [int(round(value))])
        elif kind == "Boolean":
            self.fmu.setBoolean(vr, [bool(value > 0.5)])
        else:
            (self.fmu.setReal if self.version == 2 else self.fmu.setFloat64)(vr, [float(value)])

    def close(self) -> None:
        if self._live:
            self._live = False
            try:
                if self.initialized:
                    self.fmu.terminate()
            finally:
                self.fmu.freeInstance()
                shutil.rmtree(self._unzip, ignore_errors=True)
