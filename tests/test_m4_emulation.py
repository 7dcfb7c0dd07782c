"""The controller on an emulated Cortex-M4 (qemu-system-arm -M mps2-an386, bare metal, semihosting): the
replayed seed run against the x86 build of the same precision, the emulator's instruction count, and the
errors a broken image gives.

Needs qemu-system-arm, arm-none-eabi-gcc and cc (.ci/run installs them); without them the tests that run
an image skip with the missing tool's name.
"""
from __future__ import annotations

import json

import numpy as np
import pytest
from conftest import need

from pvfc.bench import bench, embedded
from pvfc.bench.bench_trajectory import host_library, record_closed_loop, write_states
from pvfc.bench.embedded_build import EmbeddedError, ToolMissing
from pvfc.codegen.generate import render_controller

TOOLS = ("qemu-system-arm", "arm-none-eabi-gcc", "cc")
# firmware builds and emulator runs: `make test-fast` (-m "not slow") skips the module
pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def files(seed_sources):
    return seed_sources


@pytest.fixture(scope="module")
def short_run(seed_spec, files, tmp_path_factory):
    lib = host_library(seed_spec, files, tmp_path_factory.mktemp("lib"))
    return record_closed_loop(seed_spec, lib, duration=0.3)


@pytest.fixture(scope="module")
def emulation(seed_spec, files, short_run):
    need(*TOOLS)
    return embedded.m4_emulation(seed_spec, files, short_run)


def test_emulated_float_replay_equals_x86_float(emulation, short_run):
    """Each target with its own libm (newlib on the emulated Cortex-M4, glibc on x86): the float builds
    compute the same tensions bit for bit (the issue's bound is 1e-6 N), because the float build computes sin, cos
    and exp itself in IEEE float arithmetic. With one shared libm (bench/c/pvfc_libm_double.c, which
    replaces sinf/cosf/expf) both replays are unchanged: no libm function that rounds differently from
    target to target is on the float path."""
    f = emulation["float"]
    assert emulation["samples"] == f["samples"] == short_run.samples == 300
    # each target's libm: the figure bench.json reports
    assert f["max_abs_dT_vs_x86"] == 0.0 and f["max_abs_dtau_vs_x86"] == 0.0
    assert f["status_equal_x86"] and f["status_seen"] == 0
    assert emulation["max_abs_dT_vs_x86_float"] == f["max_abs_dT_vs_x86"]
    same = f["same_libm"]
    assert same["own_libm_bit_identical"]
    assert same["max_abs_dT_vs_x86"] == f["max_abs_dT_vs_x86"] and same["status_equal_x86"]
    assert emulation["max_abs_dT_vs_x86_float_same_libm"] == same["max_abs_dT_vs_x86"]
    # the float build did take effect: it is not the double replay
    assert 0 < f["max_abs_dT_vs_x86_double"] <= 1e-3


def test_emulated_double_replay_equals_x86_double(emulation):
    """Soft-float double on the Cortex-M4 against SSE2 on x86, both with the controller's own sin, cos and exp
    (<ROBOT>_OWN_MATH, as pvfc embedded builds them): IEEE arithmetic, so the tensions agree to round-off. Not
    always bit for bit: the soft-float subtraction as it runs here (libgcc's __aeabi_dsub under QEMU) rounds
    1 - 0x1.176ac65d85487p-33 to 0x1.fffffffee8953p-1 where IEEE 754 gives ...954p-1, and the seed's exp meets
    such a sum (the recorded 10-s run: 282 of 10,000 samples differ, by up to 8.9e-16 N; armhf with its
    hardware double equals x86 on every sample)."""
    d = emulation["double"]
    assert d["max_abs_dT_vs_x86"] <= 1e-12
    assert d["max_abs_dtau_vs_x86"] <= 1e-12
    assert d["status_equal_x86"]
    assert d["image"]["text"] > emulation["float"]["image"]["text"]


def test_instruction_count_is_positive_and_calibrated(emulation):
    for prec in ("float", "double"):
        e = emulation[prec]
        assert e["instructions_per_tick"] == 40.0           # -icount shift=0, 25 MHz timer
        assert abs(e["calibration_instructions_per_tick"] - 40.0) < 0.01
        assert 0 < e["loop_overhead_per_step"] < 50
        assert e["instructions_per_step"] > 1000
        assert e["instructions_per_step"] == emulation[f"instructions_per_step_{prec}"]
        assert e["resolution_per_step"] < 1.0
    # the double build is soft-float on an FPv4-SP core: many times the float build's instructions
    assert emulation["instructions_per_step_double"] > 5 * emulation["instructions_per_step_float"]
    assert "icount" in emulation["method"] and emulation["qemu"].startswith("QEMU emulator version")


def test_instruction_count_is_stable(seed_spec, files, short_run, tmp_path):
    """The emulator's count is deterministic: the same image on the same states counts the same twice."""
    need(*TOOLS)
    states = write_states(tmp_path / "states.bin", short_run)
    runs = [embedded.emulated_replay(seed_spec, files, True, states, tmp_path) for _ in range(2)]
    assert runs[0]["step_ticks"] == runs[1]["step_ticks"] > 0
    assert runs[0]["loop_ticks"] == runs[1]["loop_ticks"]
    assert runs[0]["instructions_per_step"] == runs[1]["instructions_per_step"] > 0
    np.testing.assert_array_equal(runs[0]["replay"].T, runs[1]["replay"].T)


def test_another_robot_runs_on_the_emulator(specs, controllers):
    need(*TOOLS)
    spec = specs["arm3c8"]
    files = {k: v for k, v in render_controller(spec, controllers["arm3c8"]).items() if k.endswith((".c", ".h"))}
    traj = record_closed_loop(spec, host_library(spec, files), duration=0.05)
    r = embedded.m4_emulation(spec, files, traj, precisions=("float",))
    assert r["float"]["samples"] == traj.samples
    assert r["float"]["max_abs_dT_vs_x86"] <= 1e-6 and r["float"]["same_libm"]["own_libm_bit_identical"]
    assert r["instructions_per_step_float"] > 0 and "double" not in r


# --- broken images ---------------------------------------------------------------------------------

def image(tmp_path, main_body: str):
    need("qemu-system-arm", "arm-none-eabi-gcc")
    src = f"int main(void);\nint main(void) {{\n{main_body}\n}}\n"
    return embedded.build_m4_qemu_image({"broken.c": src}, cache_dir=tmp_path / "cache").executable


def test_nonzero_exit_is_an_error_with_a_message(tmp_path):
    elf = image(tmp_path, "    return 7;")
    with pytest.raises(EmbeddedError, match=r"exited 7 \(the image's own exit status"):
        embedded.run_m4_qemu(elf, [], tmp_path)


def test_fault_is_an_error_naming_the_exception(tmp_path):
    """A bus fault (a load from an unmapped address) ends the emulation: HardFault (ipsr 3), exit 9."""
    elf = image(tmp_path, "    return *(volatile int *)0x30000000u;")
    with pytest.raises(EmbeddedError, match=r"exited 9 \(fault exception") as exc:
        embedded.run_m4_qemu(elf, [], tmp_path)
    assert "ipsr 0x00000003" in str(exc.value)


def test_hung_image_times_out(tmp_path):
    elf = image(tmp_path, "    for (;;) {\n    }")
    with pytest.raises(EmbeddedError, match="did not stop within 2 s"):
        embedded.run_m4_qemu(elf, [], tmp_path, timeout=2)


def test_replay_image_reports_bad_state_files(seed_spec, files, tmp_path):
    need(*TOOLS)
    with pytest.raises(EmbeddedError, match="(?s)exited 3 .*cannot open state file missing.bin"):
        embedded.emulated_replay(seed_spec, files, True, tmp_path / "missing.bin", tmp_path)
    (tmp_path / "odd.bin").write_bytes(b"\0" * 40)      # 40 bytes: not a whole number of 32-byte rows
    with pytest.raises(EmbeddedError, match="(?s)exited 4 .*not a whole number of rows"):
        embedded.emulated_replay(seed_spec, files, True, tmp_path / "odd.bin", tmp_path)


def test_missing_qemu_is_a_clear_error_and_a_bench_entry(seed_spec, files, short_run, monkeypatch, tmp_path):
    monkeypatch.setenv("PATH", str(tmp_path))
    with pytest.raises(ToolMissing, match="qemu-system-arm not found on PATH"):
        embedded.m4_emulation(seed_spec, files, short_run)
    entry = bench.emulation_report(seed_spec, files, short_run)
    assert "qemu-system-arm not found" in entry["error"]
    assert bench.emulation_report(seed_spec, files, short_run, cross=False) == {"error": "skipped (--no-cross)"}
    rows = bench.emulation_rows(entry)
    assert [r[1] for r in rows] == ["n/a", "n/a"] and "qemu-system-arm not found" in rows[0][2]


def test_table_rows(emulation):
    rows = bench.emulation_rows(emulation)
    assert [r[0] for r in rows] == ["Cortex-M4 (QEMU mps2-an386) float", "Cortex-M4 (QEMU mps2-an386) double"]
    assert all(r[1].endswith(" instr") for r in rows)
    assert "same libm" in rows[0][2] and "same libm" not in rows[1][2]


def test_bench_json_has_the_emulation_entry(seed_spec, tmp_path):
    """run_bench writes the entry (here skipped: --no-cross) and format_table shows it."""
    r = bench.run_bench(seed_spec, tmp_path / "bench", steps=1000, duration=0.05, samples=10, cross=False,
                        callgrind=False, master=False, cache_dir=tmp_path / "cache")
    assert r[embedded.EMULATION_KEY] == {"error": "skipped (--no-cross)"}
    assert json.loads((tmp_path / "bench" / "bench.json").read_text())[embedded.EMULATION_KEY] == r[
        embedded.EMULATION_KEY]
    table = bench.format_table(r)
    assert "Cortex-M4 (QEMU mps2-an386) float" in table and "skipped (--no-cross)" in table
