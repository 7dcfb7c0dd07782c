"""The wheel: built without setuptools warnings, and carrying every data file an installed pvfc needs
(templates, the C of the verify loop, the bench drivers and the firmware example)."""
from __future__ import annotations

import subprocess
import sys
import zipfile

import pytest
from conftest import REPO

pytestmark = pytest.mark.slow


def test_wheel_builds_cleanly_with_its_data(tmp_path):
    proc = subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "-v", str(REPO), "-w", str(tmp_path)],
                          capture_output=True, text=True, check=False, cwd=tmp_path)
    if proc.returncode != 0 and "No matching distribution found for setuptools" in proc.stdout + proc.stderr:
        pytest.skip("no package index reachable for the isolated build")
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "BuildBackendWarning" not in proc.stdout + proc.stderr
    wheel = next(tmp_path.glob("pvfc-*.whl"))
    names = set(zipfile.ZipFile(wheel).namelist())
    for needed in ("pvfc/bench/firmware/firmware.c", "pvfc/bench/firmware/cortex_m4.ld", "pvfc/bench/c/pvfc_replay.c",
                   "pvfc/runtime/c/pvfc_master.c", "pvfc/runtime/c/pvfc_io.h", "pvfc/runtime/templates/report.md.j2",
                   "pvfc/codegen/templates/api.c.j2", "pvfc/fmu/c/pvfc_fmu.c", "pvfc/robots/seed.toml",
                   "pvfc/robots/seed_scenarios.toml", "pvfc/examples/tutorial/my_arm.toml",
                   "pvfc/examples/tutorial/my_arm_scenarios.toml", "pvfc/examples/suspended/crane3.toml"):
        assert needed in names, needed
