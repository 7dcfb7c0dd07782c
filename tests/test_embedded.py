"""Embedded proof: Cortex-M4F images (warning-free, no heap/stdio, budget), armhf replay under qemu-arm
against the host build, float error, and the firmware example on both targets.

Cross tools are installed by .ci/run; without them these tests skip with the missing tool's name.
"""
from __future__ import annotations

import subprocess

import numpy as np
import pytest
from conftest import need

from pvfc.bench import embedded
from pvfc.bench.bench_trajectory import host_library, record_closed_loop, write_states
from pvfc.bench.embedded_build import CORTEX_M4, HOST, BuildRequest, build
from pvfc.codegen.cbuild import CController
from pvfc.codegen.generate import render_controller
from pvfc.modeling.start import start_configuration


@pytest.fixture(scope="module")
def files(seed_sources):
    return seed_sources


def m4(seed_spec, files, use_float: bool) -> dict:
    need("arm-none-eabi-gcc")
    return embedded.m4_report(seed_spec, files, use_float)


@pytest.mark.parametrize("use_float", [False, True], ids=["double", "float"])
def test_cortex_m4_image_is_clean(seed_spec, files, use_float):
    """Warning-free under -Wall -Wextra -Werror -pedantic (any diagnostic fails the build), linked, no heap/stdio."""
    r = m4(seed_spec, files, use_float)
    assert r["forbidden_symbols"] == []
    assert r["stack"]["dynamic"] == []
    assert r["stack"]["chain"][0]["function"] == "seed_pvfc_step"
    # The .su share must include at least the step kernel's own frame.
    assert r["stack"]["generated_code"] >= r["stack"]["chain"][0]["bytes"] > 0
    assert r["text"] > r["controller_objects_text"] // 2 > 0


# Measured, reported in bench.json and to the lead: the double build is soft-float on an FPv4-SP core.
# strict: when the kernels shrink under the budget, this turns into a failure that asks to drop the mark.
@pytest.mark.xfail(strict=True, raises=AssertionError,
                   reason="double on Cortex-M4F is soft-float: ~70 KB text, ~2.0 KB step stack")
def test_cortex_m4_double_within_budget(seed_spec, files):
    r = m4(seed_spec, files, False)
    assert r["text"] <= embedded.TEXT_BUDGET and r["stack_step"] <= embedded.STACK_BUDGET


# The seed's float image with the tension distribution over the whole null space: 30.2 KB of flash and 776 B of
# step stack (measured); it must fit pvfc embedded's default budgets, those of a 32 KiB part with 1 KiB of stack for
# the step.
def test_cortex_m4_float_fits_a_32_kib_part(seed_spec, files):
    r = m4(seed_spec, files, True)
    assert r["text"] <= embedded.TEXT_BUDGET
    assert r["stack_step"] <= embedded.STACK_BUDGET


def test_forbidden_symbol_check_finds_heap_and_stdio(tmp_path):
    """The check itself can fail: an object calling malloc and printf is flagged."""
    need("arm-none-eabi-gcc")
    src = "#include <stdio.h>\n#include <stdlib.h>\nint f(void);\nint f(void) {\n" \
          "    char *p = malloc(4);\n    printf(\"%p\\n\", (void *)p);\n    free(p);\n    return 0;\n}\n"
    res = build(BuildRequest(CORTEX_M4, (("bad.c", src),)), tmp_path)
    assert {"malloc", "printf", "free"} <= set(embedded.forbidden_symbols(CORTEX_M4, res.objects["bad.c"]))


@pytest.fixture(scope="module")
def short_run(seed_spec, files, tmp_path_factory):
    lib = host_library(seed_spec, files, tmp_path_factory.mktemp("lib"))
    return record_closed_loop(seed_spec, lib, duration=0.3)


@pytest.fixture(scope="module")
def replays(seed_spec, files, short_run):
    need("arm-linux-gnueabihf-gcc", "qemu-arm", "cc")
    return embedded.compare_replays(seed_spec, files, short_run)


def test_armhf_double_equals_host(replays, short_run):
    """Both replays have the controller's own sin, cos and exp (<ROBOT>_OWN_MATH, as pvfc embedded builds the
    double ones) and hardware double arithmetic: the same bits. The host replay against the ctypes run of the
    default build (libm's sin, cos, exp): round-off."""
    assert replays["samples"] == short_run.samples == 300
    assert replays["host_vs_ctypes_max_abs_T"] <= 1e-12
    assert replays["armhf_double_vs_host_max_abs_T"] == 0.0
    assert replays["armhf_double_vs_host_max_abs_tau"] == 0.0
    assert replays["armhf_double_status_equal"]


@pytest.mark.parametrize("use_float", [False, True], ids=["double", "float"])
def test_the_replay_reads_no_uninitialised_memory(seed_spec, files, short_run, use_float, tmp_path):
    """valgrind's memcheck on the x86 replay, whose state starts as uninitialised stack (as a firmware's may):
    no read of an undefined value decides a branch or reaches the output file. pvfc_init once compared the
    state's parameter copy before it held any."""
    need("valgrind", "cc")
    exe = embedded.build_replay(seed_spec, files, HOST, use_float).executable
    states = write_states(tmp_path / "states.bin", short_run)
    proc = subprocess.run(["valgrind", "--error-exitcode=9", "--track-origins=yes", str(exe), str(states),
                           str(tmp_path / "out.bin"), repr(float(seed_spec.controller.period))],
                          capture_output=True, text=True, check=False)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "ERROR SUMMARY: 0 errors" in proc.stderr


def test_float_error_against_double(replays):
    assert replays["float_status_equal"]
    # Single precision must differ (else the float build did not take effect) but stay under 1 mN.
    assert 0 < replays["float_vs_double_max_abs_T"] <= 1e-3


def test_firmware_runs_under_qemu(seed_spec, files, tmp_path):
    """The firmware example for armhf Linux, 5 ticks: the tensions it writes equal the host controller's."""
    need("arm-linux-gnueabihf-gcc", "qemu-arm")
    out = embedded.run_firmware_linux(seed_spec, files, iterations=5)
    lines = [line.split() for line in out.splitlines() if line.startswith("status")]
    assert len(lines) == 5 and out.splitlines()[-1] == "iterations 5 status_seen 0"
    ctl = CController(seed_spec, host_library(seed_spec, files, tmp_path))
    # The stub sensors of board_linux.c: the seed start pose (to 7 digits), at rest.
    q0, dq0 = np.array([0.275412, 1.1601192]), np.zeros(seed_spec.nq)
    np.testing.assert_allclose(q0, start_configuration(seed_spec), atol=1e-6)
    ctl.init(q0, dq0)
    for fields in lines:
        assert ctl.step(q0, dq0, seed_spec.controller.period) == int(fields[1]) == 0
        np.testing.assert_allclose([float(x) for x in fields[3:]], ctl.T, atol=1e-6)


def test_firmware_builds_for_both_targets(seed_spec, files):
    need("arm-none-eabi-gcc", "arm-linux-gnueabihf-gcc")
    for target in (embedded.CORTEX_M4, embedded.ARMHF_LINUX):
        res = embedded.build_firmware(seed_spec, files, target, use_float=False)
        assert res.executable.stat().st_size > 0
        assert embedded.symbols(target, res.executable) >= {"firmware_run", "seed_pvfc_step", "seed_pvfc_init"}


def test_disassembly_frames_agree_with_gcc_stack_usage(seed_spec, files):
    """Library frames come from the prologues in the disassembly; on our own code, where gcc's .su
    files give the exact figure, that method must reproduce it function by function."""
    need("arm-none-eabi-gcc")
    fw = embedded.build_firmware(seed_spec, files, CORTEX_M4, use_float=True)
    su = embedded.read_stack_usage(fw.stack_files())
    frames, _ = embedded.disassembly_frames(CORTEX_M4, fw.executable)
    common = {f for f in su if f in frames}
    assert {"seed_pvfc_step", "seed_pvfc_init", "firmware_run"} <= common
    assert {f: frames[f] for f in common} == {f: su[f][0] for f in common}


def test_cortex_m4_minimal_image_for_another_robot(specs, controllers):
    """Robots other than seed get a minimal init + step image on the same start-up: also clean."""
    need("arm-none-eabi-gcc")
    spec = specs["arm3c8"]
    files = {k: v for k, v in render_controller(spec, controllers["arm3c8"]).items() if k.endswith((".c", ".h"))}
    r = embedded.m4_report(spec, files, use_float=True)
    assert r["image"].startswith("bench/c/m4_image.c")
    assert r["forbidden_symbols"] == [] and r["stack"]["dynamic"] == []
    assert r["stack"]["chain"][0]["function"] == "arm3c8_pvfc_step"


# The spatial platform built without the null-space search (tension_distribution = "paper_only"): the image for a
# part that cannot hold the search (with it: about 70 KB float, 137 KB double); measured 45.4 KB and 92.8 KB.
PAPER_ONLY_FLASH = {True: 48 * 1024, False: 96 * 1024}


@pytest.mark.parametrize("use_float", [True, False], ids=["float", "double"])
def test_a_platform_without_the_search_fits_its_budget(specs, controllers, use_float):
    need("arm-none-eabi-gcc")
    spec, full = specs["spatial8_paper"], specs["spatial8"]
    r = embedded.m4_report(spec, {k: v for k, v in render_controller(spec, controllers["spatial8_paper"]).items()
                                  if k.endswith((".c", ".h"))}, use_float=use_float)
    with_search = embedded.m4_report(full, {k: v for k, v in render_controller(full, controllers["spatial8"]).items()
                                            if k.endswith((".c", ".h"))}, use_float=use_float)
    assert r["forbidden_symbols"] == [] and r["stack"]["dynamic"] == []
    assert r["text"] <= PAPER_ONLY_FLASH[use_float], r["text"]
    assert r["text"] < with_search["text"]
    if use_float:
        assert r["stack_step"] <= 1024, r["stack_step"]


def test_heap_use_in_the_linked_image_is_reported(seed_spec, files):
    """The forbidden-symbol check runs on the linked image: a controller that allocates (with a board
    providing _sbrk, so that it links at all) is reported, malloc, free and the heap hooks by name."""
    need("arm-none-eabi-gcc")
    src = files["seed_pvfc.c"]
    hook = "    p = st->p_seen;\n    arg[0] = q;\n"
    assert hook in src
    leaky = dict(files)
    leaky["seed_pvfc.c"] = (src.replace('#include "seed_pvfc.h"',
                                        '#include <stdlib.h>\n#include "seed_pvfc.h"\nvoid *volatile seed_leak;', 1)
                            .replace(hook, "    seed_leak = malloc(16);  /* volatile: not optimised away */\n"
                                     + hook, 1))
    leaky["heap_stub.c"] = ("#include <stddef.h>\nvoid *_sbrk(ptrdiff_t incr);\nstatic char heap[1024];\n"
                            "static size_t used;\nvoid *_sbrk(ptrdiff_t incr) { void *p = heap + used; "
                            "used += (size_t)incr; return p; }\n")
    report = embedded.m4_report(seed_spec, leaky, use_float=True)
    assert {"malloc", "_sbrk"} <= set(report["forbidden_symbols"])
    assert embedded.m4_report(seed_spec, files, use_float=True)["forbidden_symbols"] == []


def test_an_image_over_its_flash_budget_points_to_the_build_without_the_search(specs):
    """pvfc embedded names the build without the null-space search where an image holding it is over the flash
    budget, with that build's measured text against the same budget, and says nothing where every image fits or
    there is no search to leave out."""
    def report(text: int, budget: int) -> dict:
        return {"text": text, "text_budget": budget, "text_within_budget": text <= budget}

    over = {"double": report(137_000, 96 * 1024), "float": report(70_000, 96 * 1024)}
    hint = embedded.flash_hint(specs["spatial8"], over, {"double": 93_000})
    assert hint is not None and 'tension_distribution = "paper_only"' in hint
    assert "double 93000 B, within the budget" in hint and "float" not in hint
    both = embedded.flash_hint(specs["spatial8"], {k: report(200_000, 32 * 1024) for k in ("double", "float")},
                               {"double": 93_000})
    assert both is not None and "double 93000 B, over it too" in both and "float not measured" in both
    fits = {k: report(10_000, 32 * 1024) for k in ("double", "float")}
    assert embedded.flash_hint(specs["spatial8"], fits, {}) is None
    assert embedded.flash_hint(specs["spatial8_paper"], over, {}) is None  # nothing left to leave out
    assert embedded.flash_hint(specs["spatial8"], {"double": {"error": "build failed"}}, {}) is None
    paper = embedded.without_search(specs["spatial8"])
    assert not paper.controller.null_space_search and paper.name == "spatial8"
