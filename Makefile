# Two entry points for a fresh machine: `make demo` and `make test`.
# Each creates .venv from the pinned requirements on first use; `make test`
# also installs Debian's openscad (the tests compare against its minkowski()).
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
OUT ?= demo-out
SUDO := $(shell [ "$$(id -u)" = 0 ] || echo sudo)

.PHONY: demo test bench system-deps clean

$(BIN)/bipcad: pyproject.toml requirements.lock
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip install --quiet -r requirements.lock
	$(BIN)/pip install --quiet --no-deps -e .
	touch $@

system-deps:
	@command -v openscad >/dev/null || { echo "installing Debian's openscad"; \
	  $(SUDO) apt-get update -qq && DEBIAN_FRONTEND=noninteractive $(SUDO) apt-get install -y -qq openscad; }

demo: $(BIN)/bipcad
	$(BIN)/bipcad demo -o $(OUT)

test: $(BIN)/bipcad system-deps
	$(BIN)/python -m pytest -q

bench: $(BIN)/bipcad system-deps
	$(BIN)/python bench/bench_core.py
	$(BIN)/python bench/bench_solid.py

clean:
	rm -rf $(VENV)
