# mecanav: `make demo` runs the main job, `make test` runs every test.
# Each target sets up what it needs itself (a virtual environment in .venv).

PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
INSTALLED := $(VENV)/.installed

# Debian packages the tests use: g++ for the firmware's host build and tests,
# the arm-none-eabi toolchain to prove the core builds for the Due's Cortex-M3,
# docker-compose to validate compose.yaml, chromium and its driver for the
# console's browser tests.
DEBIAN_PACKAGES := g++ make gcc-arm-none-eabi libnewlib-arm-none-eabi \
    libstdc++-arm-none-eabi-newlib docker-compose chromium chromium-driver

.PHONY: setup debian-packages firmware firmware-lib test lint pytest demo \
    compose-test bench fuzz soak clean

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

# mypy checks what [tool.mypy] in pyproject.toml names: schemas, the runtime,
# every core and every node, with what they import.
lint: setup
	$(VENV)/bin/ruff check .
	$(VENV)/bin/ruff format --check .
	$(VENV)/bin/mypy

# Host tests, the Cortex-M3 cross-build, and the host library the simulator
# and the base_driver tests step in lock-step.
firmware: debian-packages
	$(MAKE) -C firmware test cross lib

pytest: setup debian-packages firmware
	$(PY) -m pytest

test: lint pytest

# The host library alone (what the simulator steps), without the tests and
# the cross-build: only g++ and make are needed for it.
firmware-lib:
	$(MAKE) debian-packages DEBIAN_PACKAGES="g++ make"
	$(MAKE) -C firmware lib

# Explore, map, localize and navigate in simulation (README, "Mapping and
# navigation"); the report goes to out/demo/report.html. DEMO_FLAGS passes
# more flags, e.g. DEMO_FLAGS="--speed 1 --world lab".
DEMO_FLAGS ?=
demo: setup firmware-lib
	$(PY) -m mecanav demo --out out/demo $(DEMO_FLAGS)

# Builds the images and smoke-tests them through the Docker SDK where a Docker
# engine answers; says it skipped, and why, where none does.
compose-test: setup
	@if $(PY) -m tests.deploy.compose_smoke --engine-check; then \
	    $(PY) -m pip install --quiet 'docker>=7' && \
	    $(PY) -m tests.deploy.compose_smoke; \
	fi

bench: setup
	$(PY) -m mecanav bench transport

# The nightly-style fuzz run: tests/fuzz with 200 000 inputs per parser
# instead of the 10 000 that `make test` gives each.
FUZZ_EXAMPLES ?= 200000
fuzz: setup
	MECANAV_FUZZ_EXAMPLES=$(FUZZ_EXAMPLES) $(PY) -m pytest tests/fuzz -q

# The whole stack in the simulator for SOAK_HOURS of simulated missions
# (about 30 min of wall time per simulated hour, at 2x real time).
SOAK_HOURS ?= 1
soak: setup firmware
	$(PY) -m mecanav bench soak --sim-hours $(SOAK_HOURS)

clean:
	rm -rf $(VENV) .pytest_cache .ruff_cache build *.egg-info firmware/build out
