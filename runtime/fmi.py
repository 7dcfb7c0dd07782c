"""One FMI 2.0 Co-Simulation instance through fmpy, with its raw FMI calls for the per-sample hot path."""
from __future__ import annotations

import ctypes
import shutil
import zipfile
from pathlib import Path
from typing import Callable


class FmiError(RuntimeError):
    pass


class FmuInstance:
    def __init__(self, fmu_path: Path, instance_name: str, required: list[str],
                 model_check: Callable[["FmuInstance"], None] | None = None):
        """`model_check(self)` runs on the model description, before anything is unzipped or loaded."""
        from fmpy import extract, read_model_description
        from fmpy.fmi2 import FMU2Slave

        self.path = Path(fmu_path)
        if not self.path.is_file():
            raise FmiError(f"{self.path}: no such FMU file")
        try:
            md = read_model_description(str(self.path))
        except (OSError, ValueError, KeyError, zipfile.BadZipFile) as exc:  # not a zip, bad modelDescription.xml
            raise FmiError(f"{self.path}: not a readable FMU: {exc}") from exc
        if md.coSimulation is None:
            raise FmiError(f"{self.path}: not a Co-Simulation FMU")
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
        self.fmu = FMU2Slave(guid=md.guid, unzipDirectory=self._unzip,
                             modelIdentifier=md.coSimulation.modelIdentifier, instanceName=instance_name)
        self.fmu.instantiate()
        self._live = True
        self.initialized = False  # set by the user after exitInitializationMode; terminate only then
        f = self.fmu._functions  # raw ctypes functions: no per-call list building in the hot loop
        self.set_real, self.get_real = f["fmi2SetReal"], f["fmi2GetReal"]
        self.get_integer, self.do_step = f["fmi2GetInteger"], f["fmi2DoStep"]
        self.component = self.fmu.component

    def refs(self, names: list[str]):
        return (ctypes.c_uint * len(names))(*[self.vr[n] for n in names])

    def check(self, what: str, status: int) -> None:
        if status > 1:  # worse than fmi2Warning
            raise FmiError(f"{self.path.name}: {what} returned FMI status {status}")

    def set_value(self, name: str, value: float) -> None:
        if name not in self.vr:
            raise FmiError(f"{self.path.name}: no variable {name!r} in modelDescription.xml")
        kind = self.types[name]
        if kind in ("Integer", "Enumeration"):
            self.fmu.setInteger([self.vr[name]], [int(round(value))])
        elif kind == "Boolean":
            self.fmu.setBoolean([self.vr[name]], [bool(value > 0.5)])
        else:
            self.fmu.setReal([self.vr[name]], [float(value)])

    def close(self) -> None:
        if self._live:
            self._live = False
            try:
                if self.initialized:
                    self.fmu.terminate()
            finally:
                self.fmu.freeInstance()
                shutil.rmtree(self._unzip, ignore_errors=True)
