PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
DEV_STAMP := $(VENV)/.installed-dev
# the project's bytecode, compiled once: an editable install leaves none, and where
# PYTHONDONTWRITEBYTECODE is set every process would compile ~60 modules again (~0.1 s CPU)
BYTECODE := $(BIN)/python -m compileall -q boomdyn aero viewer > /dev/null
# Pinocchio's C++ for the compiled stage and sample loops (boomdyn/base/native.py): built
# first, as the kernel build links it (~100 s of g++ when missing; without a compiler or Eigen's
# headers one line says so and the Python loops are used)
NATIVE_AUTO := $(BIN)/python -m boomdyn.base.native --auto
SETUP := $(BYTECODE) && $(NATIVE_AUTO)

.PHONY: venv test test-slow demo bench lint format clean

# runtime and the viewer: what `make demo` (and a user) needs
$(STAMP): pyproject.toml
	@echo "make: creating $(VENV) and installing boomdyn with Pinocchio, numba and the viewer (pip; 1-3 min, ~1.5 GB)"
	test -x $(BIN)/python || $(PY) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip
	$(BIN)/python -m pip install -q -e '.[viewer,pandas]'
	touch $(STAMP)

# the test tools on top (pytest, ruff, MuJoCo and PyBullet as reference engines)
$(DEV_STAMP): $(STAMP)
	@echo "make: installing the test tools and reference engines (pytest, ruff, MuJoCo, PyBullet, Dask; 1-2 min)"
	$(BIN)/python -m pip install -q -e '.[dev]'
	touch $(DEV_STAMP)

venv: $(DEV_STAMP)
	$(SETUP)

test: $(DEV_STAMP)
	$(BIN)/ruff check .
	$(SETUP)
	BOOMDYN_TREE_CHECK=1 BOOMDYN_BUILDS_EXPECTED=$$(command -v g++ > /dev/null && echo 1) \
		$(BIN)/python -m pytest -q

test-slow: $(DEV_STAMP)
	$(SETUP)
	$(BIN)/python -m pytest -q -m slow

demo: $(STAMP)
	$(SETUP)
	$(BIN)/boomdyn study --out out/

bench: $(DEV_STAMP)
	$(BIN)/python -m pip install -q -e ".[bench]"
	$(SETUP)
	for f in benchmarks/bench_*.py; do echo "== $$f"; $(BIN)/python $$f || exit 1; done

lint: $(DEV_STAMP)
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .

format: $(DEV_STAMP)
	$(BIN)/ruff format .
	$(BIN)/ruff check --fix .

clean:
	rm -rf $(VENV) out build *.egg-info .pytest_cache
