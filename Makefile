# mecanav: `make demo` runs the main job, `make test` runs every test.
# Each target sets up what it needs itself (a virtual environment in .venv).

PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
INSTALLED := $(VENV)/.installed

# Debian packages the tests use: `docker-compose config` validates compose.yaml.
DEBIAN_PACKAGES := docker-compose

.PHONY: setup debian-packages test lint pytest demo bench clean

$(INSTALLED): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[dev]'
	touch $@

setup: $(INSTALLED)

# Installs only what is missing; needs root (as CI is) or sudo.
debian-packages:
	@missing=$$(for p in $(DEBIAN_PACKAGES); do \
	    dpkg -s $$p >/dev/null 2>&1 || echo $$p; done); \
	if [ -n "$$missing" ]; then \
	    echo "installing Debian packages: $$missing"; \
	    sudo=$$( [ "$$(id -u)" = 0 ] || echo sudo ); \
	    $$sudo apt-get update -qq && \
	    DEBIAN_FRONTEND=noninteractive $$sudo apt-get install -y -qq $$missing; \
	fi

lint: setup
	$(VENV)/bin/ruff check .
	$(VENV)/bin/ruff format --check .

pytest: setup debian-packages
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
