# mecanav: `make demo` runs the main job, `make test` runs every test.
# Each target sets up what it needs itself (a virtual environment in .venv).

PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
INSTALLED := $(VENV)/.installed

.PHONY: setup test lint pytest demo bench clean

$(INSTALLED): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[dev]'
	touch $@

setup: $(INSTALLED)

lint: setup
	$(VENV)/bin/ruff check .
	$(VENV)/bin/ruff format --check .

pytest: setup
	$(PY) -m pytest

test: lint pytest

demo: setup
	@echo "The full demo (explore, map, localize, navigate in simulation) arrives"
	@echo "with the simulator and navigation services. Until then this runs the"
	@echo "transport benchmark, which exercises the foundation end to end:"
	$(PY) -m mecanav bench transport

bench: setup
	$(PY) -m mecanav bench transport

clean:
	rm -rf $(VENV) .pytest_cache .ruff_cache build *.egg-info
