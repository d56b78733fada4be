# Two entry points for a fresh machine: `make demo` and `make test`.
# Each creates .venv from the pinned requirements on first use.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
OUT ?= demo-out

.PHONY: demo test bench clean

$(BIN)/bipcad: pyproject.toml requirements.lock
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip install --quiet -r requirements.lock
	$(BIN)/pip install --quiet --no-deps -e .
	touch $@

demo: $(BIN)/bipcad
	$(BIN)/bipcad demo -o $(OUT)

test: $(BIN)/bipcad
	$(BIN)/python -m pytest -q

bench: $(BIN)/bipcad
	$(BIN)/python bench/bench_core.py

clean:
	rm -rf $(VENV)
