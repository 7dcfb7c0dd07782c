"""FMU export (FMI 2.0 and 3.0 Co-Simulation) of the PVFC controller and of the plant.

- `variables`: the FMU variable lists (value reference == index), from pvfc.modeling.variables;
- `render`: {path in the FMU: text}: generated C, the shared FMI layer of c/, adapters and XML from templates/;
- `build`: `build_fmu(spec, out_dir, fmi_version=2, plant=False) -> Path` (compile, zip);
- `commands`: `pvfc fmu`.
"""
