# Two entry points for a fresh machine: `make demo` and `make test`.
# Each creates .venv from the pinned requirements on first use; `make test`
# also installs Debian's openscad (the tests compare against its minkowski()),
# chromium (the HTML viewer is tested in it), prusa-slicer (frames and build plates are
# sliced in the tests, headless: no display needed) and, with npm ci, the glTF validator.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
OUT ?= demo-out
SUDO := $(shell [ "$$(id -u)" = 0 ] || echo sudo)

.PHONY: demo test test-fast bench system-deps clean

$(BIN)/bipcad: pyproject.toml requirements.lock
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip install --quiet -r requirements.lock
	$(BIN)/pip install --quiet --no-deps -e .
	@# numba compiles the exact frames' kernels once per install: here, not in a user's first frame
	$(BIN)/python -c "from bipcad.exact.warm import warm_kernels; warm_kernels()"
	touch $@

system-deps:
	@command -v openscad >/dev/null || { echo "installing Debian's openscad"; \
	  $(SUDO) apt-get update -qq && DEBIAN_FRONTEND=noninteractive $(SUDO) apt-get install -y -qq openscad; }
	@command -v chromium >/dev/null || { echo "installing Debian's chromium (the viewer tests)"; \
	  $(SUDO) apt-get update -qq && DEBIAN_FRONTEND=noninteractive $(SUDO) apt-get install -y -qq chromium; }
	@command -v prusa-slicer >/dev/null || { echo "installing Debian's prusa-slicer (the plates are sliced in the tests; headless)"; \
	  $(SUDO) apt-get update -qq && DEBIAN_FRONTEND=noninteractive $(SUDO) apt-get install -y -qq prusa-slicer; }
	@{ command -v node && command -v npm; } >/dev/null || { echo "installing Debian's nodejs and npm"; \
	  $(SUDO) apt-get update -qq && DEBIAN_FRONTEND=noninteractive $(SUDO) apt-get install -y -qq nodejs npm; }

# the glTF validator and playwright-core, pinned by package-lock.json (the export tests run them with node)
node_modules/.package-lock.json: package.json package-lock.json | system-deps
	npm ci --no-audit --no-fund --loglevel=error
	touch $@

# the demo's model (models/fig4.py) is a build123d part, so it needs the CAD set too
demo: $(BIN)/bipcad $(VENV)/.cad-installed
	$(BIN)/bipcad demo -o $(OUT)

# build123d and CadQuery (about 1.5 GB of OCP and VTK): the CAD front-ends, their models and the demo
$(VENV)/.cad-installed: requirements-cad.lock $(BIN)/bipcad
	$(BIN)/pip install --quiet -r requirements-cad.lock
	touch $@

# the suite, then the package as users get it: a wheel in a fresh environment and the tree on
# PYTHONPATH, each running the demo and importing every plugin (.ci/packaging); then the newest
# build123d alone and the newest CadQuery alone, each in a fresh environment running its CAD
# tests, its plugin's README and the demo (.ci/hosts: the two cannot share an environment)
test: $(BIN)/bipcad $(VENV)/.cad-installed system-deps node_modules/.package-lock.json
	$(BIN)/python -m pytest -q -n auto --dist worksteal
	PYTHON=$(PYTHON) .ci/packaging
	PYTHON=$(PYTHON) .ci/hosts

# the edit loop: the suite less its slow families and the tests that need a system package
# (openscad, chromium, prusa-slicer, node: the markers of tests/conftest.py); `make test` runs them all
FAST := not slow and not corpus and not openscad and not browser and not node and not slicer and not dask and not readme and not notebook
test-fast: $(BIN)/bipcad $(VENV)/.cad-installed
	$(BIN)/python -m pytest -q -n auto --dist worksteal -m "$(FAST)"

bench: $(BIN)/bipcad $(VENV)/.cad-installed system-deps
	$(BIN)/python bench/bench_core.py
	$(BIN)/python bench/bench_solid.py
	$(BIN)/python bench/bench_export.py
	$(BIN)/python bench/bench_cad.py
	$(BIN)/python bench/bench_real.py

clean:
	rm -rf $(VENV) node_modules
