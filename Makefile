# Quick start: `make verify` (main job) and `make test` (test suite). Both create .venv when missing.
PYTHON ?= python3
VENV   ?= .venv
PY     := $(VENV)/bin/python
PVFC   := $(VENV)/bin/pvfc
OUT    ?= build
# Python code checked by the linter and the type checker
LINTED := modeling importers codegen runtime bench fmu pvfc tests
TYPED  := modeling importers codegen

.PHONY: venv verify test test-fast fuzz lint typecheck generate bench embedded lock clean

# constraints.txt pins every dependency: the committed generated/ depends on CasADi's code generator.
$(VENV)/.installed: pyproject.toml constraints.txt
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -c constraints.txt -e '.[test,bench,dask]'
	touch $@

venv: $(VENV)/.installed

# Parallel robots under gravity: each through the whole chain (generate, both FMUs, verify with its scenarios).
PARALLEL_ROBOTS := pointmass4 planar4 spatial8

# Regenerate the committed C controllers (generated/<robot>/) from their specs.
generate: venv
	$(PVFC) generate --robot seed --out generated/seed
	$(PVFC) generate --robot arm3c8 --out generated/arm3c8

verify: venv
	$(PVFC) generate --robot seed --out $(OUT)/generated/seed
	$(PVFC) fmu --robot seed --out $(OUT)/fmu/seed
	$(PVFC) fmu --robot seed --plant --out $(OUT)/fmu/seed
	$(PVFC) verify --robot seed --out $(OUT)/verify --fmu $(OUT)/fmu/seed/seed_fmi2.fmu --quiet
	$(PVFC) verify --robot seed --out $(OUT)/verify-sweep --scenario seed_wall --sweep 32 --seed 0 --no-plots --quiet
	for r in $(PARALLEL_ROBOTS); do \
	  $(PVFC) generate --robot $$r --out $(OUT)/generated/$$r && \
	  $(PVFC) fmu --robot $$r --out $(OUT)/fmu/$$r && \
	  $(PVFC) fmu --robot $$r --plant --out $(OUT)/fmu/$$r && \
	  $(PVFC) verify --robot $$r --out $(OUT)/verify-$$r --fmu $(OUT)/fmu/$$r/$${r}_fmi2.fmu --quiet || exit 1; \
	done
	$(PVFC) bench --out $(OUT)/bench
	$(PVFC) bench --robot arm3c8 --out $(OUT)/bench-arm3c8 --no-cross
# spatial8's row (the 6-DOF platform, the costliest shipped step): its instruction counts and CasADi operations;
# no cross builds and no co-simulation master (its hour-long run), which keep make verify within 8 minutes
	$(PVFC) bench --robot spatial8 --out $(OUT)/bench-spatial8 --no-cross --no-master

lint: venv
	$(VENV)/bin/ruff check $(LINTED)

typecheck: venv
	$(VENV)/bin/mypy $(TYPED)

# pytest-xdist: one worker per core (TEST_JOBS=1 for a serial run); tests sharing a module fixture stay together.
TEST_JOBS ?= auto
PYTEST := $(PY) -m pytest -q -n $(TEST_JOBS) --dist loadgroup

test: venv lint typecheck
	$(PYTEST)

# Everything but the tests marked slow (long runs, FMU and cross builds): 83 s on 2 cores from a clean clone,
# a third of it building the five robots' C controllers (once per run) and the sympy oracles.
test-fast: venv
	$(PYTEST) -m "not slow"

# The C controller's fuzz and closed-loop campaigns (tests/test_fuzz.py) at a size worth a coffee: 200,000
# random samples per robot and precision, 60 s of closed loop per robot with 1 % bad samples.
FUZZ_STEPS ?= 200000
FUZZ_SECONDS ?= 60
fuzz: venv
	PVFC_FUZZ_STEPS=$(FUZZ_STEPS) PVFC_FUZZ_SECONDS=$(FUZZ_SECONDS) $(PY) -m pytest -q -s tests/test_fuzz.py

bench: venv
	$(PVFC) bench --out $(OUT)/bench

embedded: venv
	$(PVFC) embedded --out $(OUT)/embedded

# Re-pin the dependencies to what is installed in .venv.
lock: venv
	{ sed -n '1,3p' constraints.txt; $(PY) -m pip freeze --exclude-editable | grep -v '^pvfc'; } > constraints.txt.new
	mv constraints.txt.new constraints.txt

clean:
	rm -rf $(OUT) .pytest_cache
