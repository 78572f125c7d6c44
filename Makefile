# servo: two commands on a fresh machine: `make reproduce` and `make test`.
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed

.PHONY: install test test-fast reproduce sweeps check lint format bench clean

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[dev]'
	touch $(STAMP)

install: $(STAMP)

test: $(STAMP)
	$(BIN)/ruff check servo_cli tests benchmarks
	$(BIN)/ruff format --check servo_cli tests benchmarks
	$(BIN)/python -m pytest -q

test-fast: $(STAMP)
	$(BIN)/python -m pytest -q -m "not reproduction"

reproduce: $(STAMP)
	$(BIN)/servo run --all --force
	$(BIN)/servo report

sweeps: $(STAMP)
	@for s in experiments/sweeps/*.toml; do $(BIN)/servo sweep $$(basename $$s .toml) || exit 1; done

check: $(STAMP)
	$(BIN)/servo check

lint: $(STAMP)
	$(BIN)/ruff check servo_cli tests benchmarks
	$(BIN)/ruff format --check servo_cli tests benchmarks

format: $(STAMP)
	$(BIN)/ruff check --fix servo_cli tests benchmarks
	$(BIN)/ruff format servo_cli tests benchmarks

bench: $(STAMP)
	@for b in benchmarks/bench_*.py; do echo "== $$b"; $(BIN)/python $$b || exit 1; done

clean:
	rm -rf $(VENV) .pytest_cache .ruff_cache build *.egg-info
	find . -name __pycache__ -type d -prune -exec rm -rf {} +
