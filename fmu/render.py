"""Render the files of a controller or plant FMU: {path inside the FMU: text}.

Rendering returns strings; fmu.build does the I/O and the compiling. The C sources are the
generated controller of `pvfc generate` (render_controller) or the CasADi plant kernels, the
hand-written shared FMI layer of fmu/c/, and a small adapter rendered from the variable list.
"""
from __future__ import annotations

import hashlib
import re
import uuid
from dataclasses import dataclass
from functools import lru_cache
from importlib import resources

import casadi as ca
import jinja2

from pvfc import __version__
from pvfc.codegen.generate import banner, casadi_sources, render_controller, spec_hash
from pvfc.modeling import interface as itf
from pvfc.modeling.plant import WALL_PARAMS, Plant
from pvfc.modeling.robot import robot_model
from pvfc.modeling.spec import RobotSpec
from pvfc.modeling.variables import STATUS_ALL_BITS, STATUS_BITS, parameter_range

from .variables import ENUMERATIONS, WALL_FMU_NAMES, FmuVariable, controller_variables, plant_variables, used_units

# Bump when the FMU's C layer or layout changes in a way that makes old states/binaries incompatible.
FMU_FORMAT_VERSION = "6"
SHARED_C = ("pvfc_fmu.h", "pvfc_fmu.c")
FMI_LAYER = {2: "fmi2Functions.c", 3: "fmi3Functions.c"}
LOG_CATEGORIES = (
    ("logEvents", "initialization and changes of the status output"),
    ("logStatusWarning", "non-finite inputs and bad samples (a safe tension is held)"),
    ("logStatusError", "refused calls: unknown value reference, wrong type, wrong state, bad argument"),
)
FMI3_TYPES = {"Real": "Float64", "Integer": "Int32", "Boolean": "Boolean", "Enumeration": "Enumeration"}
SIM_SECONDS = 10.0  # the seed scenarios run 10 s
# DefaultExperiment tolerance: the FMUs step with fixed-step methods (the controller is discrete, the plant
# fixed-step RK4), so it only tells an importer's own error control what relative accuracy is meant.
DEFAULT_TOLERANCE = 1e-6


@dataclass(frozen=True)
class FmuKind:
    plant: bool

    @property
    def label(self) -> str:
        return "plant" if self.plant else "controller"

    def model_identifier(self, spec: RobotSpec) -> str:
        return f"{spec.name}_plant" if self.plant else f"{spec.name}_pvfc"


def xml_comment(text: str) -> str:
    """`text` as the body of an XML comment, which must not contain "--" nor end with "-" (a spec file named
    my--robot.toml), nor hold characters XML cannot (U+FFFD instead)."""
    text = re.sub("[\x00-\x08\x0b\x0c\x0e-\x1f\ud800-\udfff\ufffe\uffff]", "\ufffd", str(text))
    while "--" in text:
        text = text.replace("--", "- -")
    return text + " " if text.endswith("-") else text


def template_env() -> jinja2.Environment:
    env = jinja2.Environment(loader=jinja2.PackageLoader("pvfc.fmu", "templates"),
                             trim_blocks=True, lstrip_blocks=True, keep_trailing_newline=True,
                             undefined=jinja2.StrictUndefined)
    env.filters["xml_comment"] = xml_comment
    return env


def shared_c_file(name: str) -> str:
    return resources.files("pvfc.fmu").joinpath("c", name).read_text(encoding="utf-8")


def instantiation_token(spec: RobotSpec, plant: bool) -> str:
    """GUID of FMI 2 / instantiationToken of FMI 3, from the content hash: same input, same token."""
    kind = FmuKind(plant)
    text = f"{spec_hash(spec)}:pvfc {__version__}:fmu {FMU_FORMAT_VERSION}:{kind.label}"
    return "{" + str(uuid.UUID(hex=hashlib.sha256(text.encode()).hexdigest()[:32])) + "}"


@lru_cache(maxsize=8)
def _controller_sources(spec: RobotSpec) -> tuple[tuple[str, str], ...]:
    # CasADi code generation takes a second or two: share it between the FMI 2 and 3 builds.
    files = render_controller(spec)
    return tuple(sorted((k, v) for k, v in files.items() if k.endswith((".c", ".h"))))


@lru_cache(maxsize=8)
def _plant_sources(spec: RobotSpec) -> tuple[tuple[str, str], ...]:
    model = robot_model(spec)
    plant = Plant(model)
    base = f"{spec.name}_plant_casadi"
    # the plant's own name for the forward kinematics: the controller FMU has <robot>_forward_kinematics
    fk = ca.Function(f"{spec.name}_plant_forward_kinematics", [model.q], [model.x], ["q"], ["x"])
    source, header = casadi_sources([plant.rk4_step(1), plant.energy, fk], base)
    top = f"/* {banner(spec)} */\n"
    return ((f"{base}.c", top + source), (f"{base}.h", top + header))


def _plant_wiring(spec: RobotSpec, variables: tuple[FmuVariable, ...]) -> dict:
    """What the plant's model.h / model.c take from the variable list: the scalar outputs (the task point's
    position, the energies), the wall parameters' members and the wall vector's entries in WALL_PARAMS order
    (0.0 for an entry this robot's FMU does not expose: a planar robot's wall_nz)."""
    by_name = {v.name: v for v in variables}
    scalar_outputs = [v for v in variables if v.causality == "output" and "[" not in v.field]
    position = [p.name for p in itf.plant_outputs(spec) if p.name in ("x", "y", "z")]
    assert position == ["x", "y", "z"][:spec.space], position  # the forward kinematics' entries, in order
    wall = [by_name[name] for name in WALL_FMU_NAMES if name in by_name]
    entries = []
    for name in WALL_FMU_NAMES:
        v = by_name.get(name)
        entries.append((name, "0.0" if v is None else f"d->{v.field} ? 1.0 : 0.0" if v.type == "Boolean"
                        else f"d->{v.field}"))
    return dict(n_wall=len(WALL_PARAMS), scalar_outputs=scalar_outputs, position=position,
                wall_members=[v for v in wall if v.type == "Real"], wall_flags=[v for v in wall if v.type == "Boolean"],
                wall_entries=entries)


def _context(spec: RobotSpec, variables: tuple[FmuVariable, ...], plant: bool) -> dict:
    kind = FmuKind(plant)
    inputs = [v for v in variables if v.causality == "input"]
    outputs = [v for v in variables if v.causality == "output"]
    # Controller outputs are direct feedthrough of every input; plant outputs depend on no input.
    deps = [] if plant else inputs
    used = {v.declared_type for v in variables if v.declared_type}
    enum_types = [t for t in ENUMERATIONS.values() if t[0] in used]
    by_name = {v.name: v for v in variables}
    array_params = []
    if not plant:
        for name in ("T_min", "T_max"):
            array_params.append(dict(name=name, reduce="largest" if name == "T_min" else "smallest",
                                     first=f"{name}1", last=f"{name}{spec.nt}"))
            assert by_name[name].field == name and by_name[f"{name}1"].field == f"par.{name}[0]"
    out_members = [(p.name, 0 if p.scalar else p.dim(spec)) for p in itf.output_ports() if not p.flags]
    return dict(
        banner=banner(spec), version=__version__, name=spec.name, NAME=spec.name.upper(),
        nq=spec.nq, nt=spec.nt, model_identifier=kind.model_identifier(spec),
        model_name=f"{spec.name} {'plant' if plant else 'PVFC controller'}",
        description=(f"{spec.description}: " + ("cable robot plant, RK4, optional compliant wall" if plant
                                                 else "PVFC controller with tension distribution")),
        token=instantiation_token(spec, plant), variables=variables, inputs=inputs, outputs=outputs,
        dependency_indices=[v.vr + 1 for v in deps], dependency_vrs=[v.vr for v in deps],
        units=used_units(variables), log_categories=LOG_CATEGORIES, fmi3_types=FMI3_TYPES,
        stop_time=repr(SIM_SECONDS), step_size=repr(spec.controller.period), status_bits=STATUS_BITS,
        status_all_bits=STATUS_ALL_BITS, h_max_limit=repr(parameter_range("h_max")[1]),
        tolerance=repr(DEFAULT_TOLERANCE), enum_types=enum_types,
        array_params=array_params, out_members=out_members,
        state_scalars=[p.name for p in itf.STATE if p.scalar],
    )


def render_fmu(spec: RobotSpec, fmi_version: int = 2, plant: bool = False) -> dict[str, str]:
    """All text files of the FMU, keyed by their path inside the archive."""
    if fmi_version not in FMI_LAYER:
        raise ValueError(f"fmi_version must be 2 or 3, got {fmi_version!r}")
    env = template_env()
    if plant:
        variables = plant_variables(spec)
        generated = dict(_plant_sources(spec))
        ctx = _context(spec, variables, plant=True)
        base = f"{spec.name}_plant_casadi"
        ctx.update(casadi_base=base, rk4=f"{spec.name}_plant_rk4", energy=f"{spec.name}_plant_energy",
                   fk=f"{spec.name}_plant_forward_kinematics", **_plant_wiring(spec, variables))
        model_h, model_c = "plant_model.h.j2", "plant_model.c.j2"
    else:
        variables = controller_variables(spec)
        generated = dict(_controller_sources(spec))
        ctx = _context(spec, variables, plant=False)
        model_h, model_c = "controller_model.h.j2", "controller_model.c.j2"
    sources: dict[str, str] = dict(generated)
    sources["model.h"] = env.get_template(model_h).render(ctx)
    sources["model.c"] = env.get_template(model_c).render(ctx)
    for name in SHARED_C + (FMI_LAYER[fmi_version],):
        sources[name] = shared_c_file(name)
    c_sources = sorted(n for n in sources if n.endswith(".c"))
    ctx["c_sources"] = c_sources
    files = {f"sources/{k}": v for k, v in sources.items()}
    if fmi_version == 2:
        files["modelDescription.xml"] = env.get_template("modelDescription2.xml.j2").render(ctx)
    else:
        files["modelDescription.xml"] = env.get_template("modelDescription3.xml.j2").render(ctx)
        files["sources/buildDescription.xml"] = env.get_template("buildDescription.xml.j2").render(ctx)
    return files
