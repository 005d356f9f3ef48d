# The README's two commands: `make run` (the main job) and `make test`. Both set up
# everything on a fresh Debian machine first (Debian packages, .venv, the package) and reuse
# what is already there on a second run.

VENV        := .venv
PY          := $(VENV)/bin/python
PIP         := $(VENV)/bin/pip
STAMP       := $(VENV)/.clasp-installed
SUDO        := $(shell [ "$$(id -u)" -eq 0 ] || echo sudo)
DEB_PACKAGES := build-essential cmake pkg-config libeigen3-dev libceres-dev python3 python3-venv libegl1 libgl1 libgl1-mesa-dri libglib2.0-0 libusb-1.0-0 \
                gcc-avr avr-libc arduino-mk arduino-core-avr simavr libsimavr-dev libelf-dev liburdfdom-tools
SOURCES     := $(shell find cpp python -type f -not -name '*.pyc' 2>/dev/null) CMakeLists.txt pyproject.toml

.PHONY: setup run test lint stubs bench debian-packages

setup: $(STAMP)

debian-packages:
	@missing=""; for p in $(DEB_PACKAGES); do \
	  dpkg-query -W -f='$${Status}' $$p 2>/dev/null | grep -q "install ok installed" || missing="$$missing $$p"; \
	done; \
	if [ -n "$$missing" ]; then \
	  echo "installing Debian packages:$$missing"; \
	  $(SUDO) apt-get update -qq && DEBIAN_FRONTEND=noninteractive $(SUDO) apt-get install -y -qq $$missing; \
	fi

$(VENV)/bin/python:
	python3 -m venv $(VENV)

# Build requirements (pyproject.toml's) go into the venv so that rebuilds reuse build/ (no isolated env).
$(STAMP): $(SOURCES) | debian-packages $(VENV)/bin/python
	$(PIP) install -q --upgrade pip
	$(PIP) install -q "scikit-build-core>=0.10" "pybind11>=2.12" "mujoco==4.2.0"
	$(PIP) install -q --no-build-isolation ".[test]"
	touch $@

# The main job: the autonomous harvest on the simulated Tifton site.
run: setup
	$(VENV)/bin/clasp harvest --site tifton

# The native modules' type stubs, generated from the built modules (a test checks they match them).
stubs: setup
	$(VENV)/bin/pybind11-stubgen clasp_cli._native clasp_cli._bands -o python

# The linter and the formatter's check first: a tree that does not pass them is not tested.
lint: setup
	$(VENV)/bin/ruff check python tests bench
	$(VENV)/bin/ruff format --check python tests bench

test: lint
	$(PY) -m pytest -q

bench: setup
	$(PIP) install -q ".[bench]" --no-build-isolation
	$(PY) bench/ik.py
	$(PY) bench/dexterity.py
	$(PY) bench/sim.py
	$(PY) bench/devices.py
	$(PY) bench/harvest.py
	$(PY) bench/detect.py
	$(PY) bench/global_stage.py
	$(PY) bench/motion.py
	$(PY) bench/eval.py
