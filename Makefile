# redundant_imu_fdi: the two commands are `make demo` and `make test` (`make help` lists all).
# Each sets up what it needs on first use (make setup): a .venv with the pinned
# ros-jazzy-* wheels and the other dependencies, the interface package built into it,
# and this package installed in the layout `ros2 run` expects.

SHELL := /bin/bash
PYTHON ?= $(shell command -v python3.11 || command -v python3)
VENV := $(CURDIR)/.venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.setup-done
# the numba kernels' cache, warmed again when the kernel's source changes (a pull that changes it
# would otherwise leave the first node compiling for a minute or more, past its start-up wait)
KERNELS := $(VENV)/.kernels-warm
MSG_BUILD := $(CURDIR)/.build/redundant_imu_fdi_msgs

# DDS stays on 127.0.0.1 (loopback-only Fast DDS profile); each make run gets its own
# domain unless ROS_DOMAIN_ID is already set. The variables are those of scripts/env.sh
# (from redundant_imu_fdi/dds_loopback.py), which every target that runs ROS sources: the
# same line a user's shell takes (`source scripts/env.sh`, or `make shell`).
ROS_DOMAIN_ID ?= $(shell echo $$(( 100 + $$$$ % 100 )))
export ROS_DOMAIN_ID
ENV := source $(CURDIR)/scripts/env.sh &&

.PHONY: help setup shell test test-fast lint lint-fix demo bench results bags excerpt params clean distclean

help:
	@echo 'make demo        the simulated demo (node, player, dashboard)'
	@echo 'make test        every test: unit, dds, slow and linter layers (what CI runs); the tests'
	@echo '                 that reach DDS (marker serial) in one process beside the rest (niced)'
	@echo 'make test-fast   the unit layer only (no DDS, no node process, no slow study)'
	@echo '                 on 2 xdist workers, a module per worker, each worker its own ROS_DOMAIN_ID'
	@echo '                 (JOBS=1: one process, e.g. for one module),'
	@echo '                 from the threshold seed (SEED=0: none)'
	@echo '                 narrow either: TESTS=test/test_x.py PYTEST_ARGS="-k name"'
	@echo '                 or pick layers: make test PYTEST_ARGS="-m '"'"'not dds and not slow'"'"'"'
	@echo 'make lint        ament_flake8 and ament_pep257 (lint-fix: the mechanical fixes)'
	@echo 'make params      regenerate the parameter file and tables from params_spec.py'
	@echo 'make bench       the benchmarks into docs/bench.md (long)'
	@echo 'make results     the results into docs/results.md (long; REALDATA=...)'
	@echo 'make bags        the committed bags; make excerpt: the real-data excerpt'
	@echo 'make setup       the .venv (first use of any target does it)'
	@echo 'make shell       a shell with the venv tools and the loopback DDS environment'
	@echo 'make clean       builds and logs; make distclean: also the .venv'

setup: $(STAMP) $(KERNELS)
	@$(ENV) $(PY) -m redundant_imu_fdi.ros.install_layout $(VENV)

$(STAMP): requirements.lock setup.py setup.cfg package.xml msg_defs/CMakeLists.txt msg_defs/package.xml $(wildcard msg_defs/msg/*.msg)
	@echo "== setting up $(VENV) (first run only)"
	@test -x $(PY) || $(PYTHON) -m venv $(VENV) || { \
	  echo "python venv module missing; installing python3-venv"; \
	  apt-get update -qq && apt-get install -y -qq python3-venv && $(PYTHON) -m venv $(VENV); }
	$(PY) -m pip install -q --disable-pip-version-check -r requirements.lock
	$(ENV) source $(VENV)/bin/activate && \
	  cmake -S msg_defs -B $(MSG_BUILD) -DCMAKE_INSTALL_PREFIX=$(VENV) -DBUILD_TESTING=OFF \
	    -DPython3_EXECUTABLE=$(PY) > $(CURDIR)/.build/msgs.log 2>&1 || { cat $(CURDIR)/.build/msgs.log; exit 1; }
	$(ENV) source $(VENV)/bin/activate && cmake --build $(MSG_BUILD) -j2 >> $(CURDIR)/.build/msgs.log 2>&1 \
	  && cmake --install $(MSG_BUILD) >> $(CURDIR)/.build/msgs.log 2>&1 || { tail -50 $(CURDIR)/.build/msgs.log; exit 1; }
	$(PY) -m pip install -q --disable-pip-version-check --no-deps --no-build-isolation -e .
	$(ENV) $(PY) -m redundant_imu_fdi.fast.warm
	@touch $(STAMP)
	@echo "== setup done"

# an interactive shell with the venv's tools and the ROS / DDS environment of the targets
# (the README's commands work in it; `exit` leaves)
shell: setup
	@$(ENV) echo "redundant_imu_fdi: venv tools on PATH, loopback DDS, ROS_DOMAIN_ID=$$ROS_DOMAIN_ID (exit to leave)" && exec bash -i

$(KERNELS): $(STAMP) redundant_imu_fdi/fast/monitor_kernel.py
	@$(ENV) $(PY) -m redundant_imu_fdi.fast.warm
	@touch $@

$(MSG_BUILD):
	mkdir -p $@

$(STAMP): | $(MSG_BUILD)

# The test layers (markers given in test/conftest.py): unit (the default), dds (node processes,
# rclpy nodes), slow (soak, long Monte Carlo, colcon, bench, long real-data studies), linter.
# `make test` runs all of them (CI: .ci/run); `make test-fast` the unit layer only.
# TESTS / PYTEST_ARGS narrow a run: make test TESTS=test/test_monitor.py PYTEST_ARGS='-k calib'
# or a layer: make test PYTEST_ARGS="-m 'not dds'". pytest exits 5 when nothing is selected.
TESTS ?= test
PYTEST_ARGS ?=
# JOBS test processes (pytest-xdist), 2 by default (JOBS=1: one process). Each worker runs on a
# ROS_DOMAIN_ID of its own (the run's plus its index, test/conftest.py), so the node tests of
# both workers never see each other's nodes and topics; each module runs whole in one worker, in
# its order (--dist loadfile), its module-scoped fixtures (node runs, replays) computed once.
JOBS ?= 2
XDIST := $(if $(filter-out 0 1,$(JOBS)),-n $(JOBS) --dist loadfile)
# Bytecode is written (test/__pycache__, gitignored) even where PYTHONDONTWRITEBYTECODE is set:
# otherwise each test process rewrites the asserts of all 85 test modules again (~10 s of CPU
# each, half of its collection).
PYTEST := env -u PYTHONDONTWRITEBYTECODE $(PY) -m pytest -q -p no:cacheprovider
# The threshold roots the tests design (test/threshold_designs.txt), computed on every core
# before the run into a seed under .build that each run starts from (scripts/threshold_seed.py;
# quick once it holds them all). SEED=0 skips it: every run designs its roots itself.
SEED ?= 1
# Every test process (and what it starts) with BLAS on one thread: the designs run on one anyway
# (redundant_imu_fdi/blas.py), and the tests' other numpy calls are small; a second BLAS thread
# per process only spun beside the other test processes (the suite took 856 s of CPU with BLAS's
# default, 819 s on one thread).
ONE_BLAS := export OPENBLAS_NUM_THREADS=1 OMP_NUM_THREADS=1 MKL_NUM_THREADS=1 &&
SEED_BASE := $(CURDIR)/.build/test_threshold_seed
WITH_SEED := $(if $(filter 1,$(SEED)),seed=$$($(PY) scripts/threshold_seed.py build $(SEED_BASE)) \
  && export REDUNDANT_IMU_FDI_TEST_SEED=$$seed &&,)
# make test on JOBS workers: the tests that reach DDS (marker serial: the dds layer and the slow
# tests with node processes, e.g. the bench's 1 kHz runs; timing-sensitive) in one process, at
# the same time as everything else on the workers under `nice -n 19`. The one process and its
# node processes take the CPU they need first (they mostly wait on bags played in real time);
# the workers fill the rest. Two node modules never run at once: with node modules on both
# workers (2 shared cores), node tests lost samples and saw channels go stale. The serial run is
# on a ROS_DOMAIN_ID of its own (the workers' are the next ones, test/conftest.py) and writes to
# $(SERIAL_LOG), shown when both are done. A PYTEST_ARGS with its own -m is one run.
# Exit: the first failure's, 5 only when neither selected anything.
SPLIT := $(if $(XDIST),$(if $(filter -m,$(PYTEST_ARGS)),,1))
SERIAL_LOG := $(CURDIR)/.build/test-serial.log
# the workers' base domain: past the serial run's, inside Fast DDS's 0-232
WORKER_DOMAIN := w=$$(( ROS_DOMAIN_ID + 1 + $(JOBS) <= 232 ? ROS_DOMAIN_ID + 1 : ROS_DOMAIN_ID - 1 - $(JOBS) ))
test: setup
ifeq ($(SPLIT),1)
	@mkdir -p $(dir $(SERIAL_LOG))
	$(ENV) $(ONE_BLAS) $(WITH_SEED) $(WORKER_DOMAIN) && { \
	  $(PYTEST) -p no:xdist -m serial $(PYTEST_ARGS) $(TESTS) >$(SERIAL_LOG) 2>&1 & s=$$!; \
	  ROS_DOMAIN_ID=$$w nice -n 19 $(PYTEST) $(XDIST) -m 'not serial' $(PYTEST_ARGS) $(TESTS); \
	  a=$$?; echo "== waiting for the serial run (progress: $(SERIAL_LOG))"; wait $$s; b=$$?; \
	  echo "== the tests that reach DDS (marker serial, one process, beside the above):"; \
	  cat $(SERIAL_LOG); \
	  if [ $$a = 5 ] && [ $$b = 5 ]; then exit 5; fi; \
	  for r in $$a $$b; do case $$r in 0|5) ;; *) exit $$r ;; esac; done; }
else
	$(ENV) $(ONE_BLAS) $(WITH_SEED) $(PYTEST) $(XDIST) $(PYTEST_ARGS) $(TESTS)
endif

test-fast: setup
	$(ENV) $(ONE_BLAS) $(WITH_SEED) $(PYTEST) $(XDIST) -m unit $(PYTEST_ARGS) $(TESTS)

# ament_flake8 and ament_pep257 (the pinned ros-jazzy-* wheels) with their own ament
# configuration (flake8: max line length 99, google import order, the ament plugin set;
# pep257: the "ament" convention), over the Python of the package. Both always run; the
# target fails if either finds an error. `make test` runs the same through test/test_lint.py
# (the `linter` tests) over the files not passed as they are now (test/lint_runner.py, keys in
# .build/lint_clean). Mechanical findings: `make lint-fix` (scripts/lint_fix.py).
LINT_PATHS := redundant_imu_fdi test launch scripts setup.py

lint: setup
	@$(ENV) rc=0; \
	echo "== ament_flake8"; $(VENV)/bin/ament_flake8 $(LINT_PATHS) || rc=1; \
	echo "== ament_pep257"; $(VENV)/bin/ament_pep257 $(LINT_PATHS) || rc=1; \
	exit $$rc

lint-fix: setup
	$(ENV) $(PY) scripts/lint_fix.py $(LINT_PATHS)

# config/redundant_imu_fdi.yaml and the parameter tables of README.md and
# docs/architecture.md, from redundant_imu_fdi/params_spec.py (a test checks they are current)
params: setup
	$(ENV) $(PY) -m redundant_imu_fdi.params_docs

demo: setup
	$(ENV) $(PY) -m redundant_imu_fdi.cli.demo

bench: setup
	$(ENV) $(PY) -m redundant_imu_fdi.bench.report --out docs

results: setup
	$(ENV) $(PY) -m redundant_imu_fdi.cli.results --out docs --realdata $(REALDATA)

bags: setup
	$(ENV) $(PY) scripts/make_bags.py bags

# the real-data excerpt (bags/mimu4444_exp1_excerpt.*) from the shared recordings
REALDATA ?= $(CURDIR)/../shared/realdata/mimu4444
excerpt: setup
	$(ENV) $(PY) scripts/make_realdata_excerpt.py --data $(REALDATA) --out bags

clean:
	rm -rf .build .ros_log out .pytest_cache

distclean: clean
	rm -rf $(VENV)
