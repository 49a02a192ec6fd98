PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
DEV_STAMP := $(VENV)/.installed-dev
# the project's bytecode, compiled once: an editable install leaves none, and where
# PYTHONDONTWRITEBYTECODE is set every process would compile ~60 modules again (~0.1 s CPU)
BYTECODE := $(BIN)/python -m compileall -q boomdyn aero viewer > /dev/null
# what setup.py compiles the Pinocchio extension with (pyproject's [build-system] requires),
# installed into the venv first so that the editable install builds without an isolated build
# environment
BUILD_REQUIRES = $(BIN)/python -c "import tomllib; \
	print(' '.join(tomllib.load(open('pyproject.toml', 'rb'))['build-system']['requires']))"
# `pip install -q` says nothing while g++ compiles the extension (~2 min): a line every 30 s meanwhile.
# The heartbeat (and its sleep) is stopped however pip ends: done, failed or interrupted.
HEARTBEAT := ( trap 'kill $$s 2> /dev/null; wait $$s; exit 0' TERM; while :; do sleep 30 & s=$$!; wait $$s; \
	echo "make: still installing (pip: the dependencies, then the C++ extension) ..."; done ) 2> /dev/null & hb=$$!; \
	trap 'kill $$hb 2> /dev/null' EXIT; trap 'exit 130' INT TERM HUP;

.PHONY: venv test test-slow demo bench lint format clean

# runtime and the viewer: what `make demo` (and a user) needs
$(STAMP): pyproject.toml setup.py boomdyn/base/pinshim.cpp
	@echo "make: creating $(VENV) and installing boomdyn with Pinocchio, numba and the viewer (pip; 2-4 min, ~1.5 GB)"
	test -x $(BIN)/python || $(PY) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip
	$(BIN)/python -m pip install -q $$($(BUILD_REQUIRES))
	@echo "make: installing boomdyn; it compiles its Pinocchio extension (g++, 1-3 min; without a compiler boomdyn installs without it and runs slower)"
	@$(HEARTBEAT) $(BIN)/python -m pip install -q --no-build-isolation -e '.[viewer,pandas]'
	touch $(STAMP)

# the test tools on top (pytest, ruff, MuJoCo and PyBullet as reference engines): the dev extra of
# the boomdyn installed above (`pip install -e '.[dev]'` would compile its extension once more)
$(DEV_STAMP): $(STAMP)
	@echo "make: installing the test tools and reference engines (pytest, ruff, MuJoCo, PyBullet, Dask; 1-2 min)"
	$(BIN)/python -m pip install -q 'boomdyn[dev]'
	touch $(DEV_STAMP)

venv: $(DEV_STAMP)

# BOOMDYN_BUILDS_EXPECTED: where g++ exists the Pinocchio extension must have been built
test: $(DEV_STAMP)
	$(BIN)/ruff check .
	$(BYTECODE)
	BOOMDYN_TREE_CHECK=1 BOOMDYN_BUILDS_EXPECTED=$$(command -v g++ > /dev/null && echo 1) \
		$(BIN)/python -m pytest -q

test-slow: $(DEV_STAMP)
	$(BYTECODE)
	$(BIN)/python -m pytest -q -m slow

demo: $(STAMP)
	$(BYTECODE)
	$(BIN)/boomdyn study --out out/

bench: $(DEV_STAMP)
	$(BIN)/python -m pip install -q 'boomdyn[bench]'
	$(BYTECODE)
	for f in benchmarks/bench_*.py; do echo "== $$f"; $(BIN)/python $$f || exit 1; done

lint: $(DEV_STAMP)
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .

format: $(DEV_STAMP)
	$(BIN)/ruff format .
	$(BIN)/ruff check --fix .

clean:
	rm -rf $(VENV) out build *.egg-info .pytest_cache boomdyn/base/_pinshim.*.so
