# Quick start: `make verify` (main job) and `make test` (test suite). Both create .venv when missing.
PYTHON ?= python3
VENV   ?= .venv
PY     := $(VENV)/bin/python
PVFC   := $(VENV)/bin/pvfc
OUT    ?= build

.PHONY: venv verify test generate bench embedded clean

$(VENV)/.installed: pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[test,bench]'
	touch $@

venv: $(VENV)/.installed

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
	$(PVFC) bench --out $(OUT)/bench

test: venv
	$(PY) -m pytest -q

bench: venv
	$(PVFC) bench --out $(OUT)/bench

embedded: venv
	$(PVFC) embedded --out $(OUT)/embedded

clean:
	rm -rf $(OUT) .pytest_cache
