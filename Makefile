# Scout toolchain. The two commands a new user runs: `make demo` and `make test`.
# Each does its own set-up: Debian packages (apt-get, when missing), .venv, pip install -e .[dev].
SHELL := /bin/bash
VENV   := .venv
PY     := $(VENV)/bin/python
BUILD  := build
ROBOT  ?= scout3
DEB_PACKAGES := gcc-avr avr-libc binutils-avr simavr libsimavr-dev libsimavrparts1 libelf-dev avrdude pkg-config arduino-core-avr

.PHONY: all setup deps venv demo test bench robustness clean
all: firmware

# Debian packages: installed only when one is missing (needs root, as on this project's machines).
deps: $(BUILD)/.deps-ok
$(BUILD)/.deps-ok:
	@missing=""; for p in $(DEB_PACKAGES); do dpkg -s $$p >/dev/null 2>&1 || missing="$$missing $$p"; done; \
	if [ -n "$$missing" ]; then \
	  echo "installing Debian packages:$$missing"; \
	  if [ "$$(id -u)" != 0 ]; then echo "error: need root to apt-get install$$missing" >&2; exit 1; fi; \
	  apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq $$missing >/dev/null; \
	fi
	@mkdir -p $(BUILD) && touch $@

venv: $(VENV)/.installed
$(VENV)/.installed: pyproject.toml
	@test -x $(PY) || python3 -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip >/dev/null
	$(PY) -m pip install -q -e '.[dev]'
	@touch $@

setup: deps venv

# The firmware, the simulator bridge and their generated inputs live in their own fragments.
-include firmware/firmware.mk
-include firmware/fuzz/fuzz.mk
-include hil_sim/hil.mk

# The main job: line_traj with both arms on the simulated robot (the real firmware on simavr).
demo: setup firmware hil-bridge
	$(PY) -m scout_host run line_traj --arms both

# The suite on every core (pytest-xdist), a module's tests on one worker (module fixtures run
# once); TEST_WORKERS=0 runs it in this process alone.
TEST_WORKERS ?= auto
test: setup firmware hil-bridge
	$(PY) -m pytest -q -n $(TEST_WORKERS) --dist loadscope

# Slow measurements; each writes its results under build/bench/.
BENCH_TARGETS ?=
bench: setup $(BENCH_TARGETS)
	$(PY) -m scout_codegen.bench
	$(PY) -m scout_codegen.cli accuracy --robot scout3 --traj line_traj --out $(BUILD)/bench
	$(MAKE) hil-bridge
	$(PY) -m scout_bench.law_bench --out $(BUILD)/bench
	$(PY) -m scout_bench.streaming --out $(BUILD)/bench
	$(PY) -m scout_bench.hil
	$(MAKE) firmware
	$(PY) -m scout_bench.live_view_cost --out $(BUILD)/bench
	$(PY) -m pytest -q -m bench -p no:cacheprovider -o addopts="" || test $$? -eq 5

# Robustness figures: fuzzing, the signature cost, then garbage on the wire, the
# fault-injecting link, random resets, the long run and the bad-input catalogue on the simulated
# robot; one table in build/robustness/results.md and .json. ROBUST_ARGS e.g. --long-seconds 3600.
ROBUST_FUZZ_SECONDS ?= 120
ROBUST_ARGS ?=
robustness: setup firmware hil-bridge
	$(MAKE) fuzz FUZZ_SECONDS=$(ROBUST_FUZZ_SECONDS)
	$(PY) -m pytest -q -p no:cacheprovider tests/robustness/test_signing_simavr.py
	$(PY) -m scout_bench.robustness --out $(BUILD)/robustness $(ROBUST_ARGS)

clean:
	rm -rf $(BUILD)
