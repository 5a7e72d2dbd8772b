# Two commands for a new user: `make demo` and `make test` (see README.md).
# DISTRO=jazzy (default, ROS 2 LTS) or DISTRO=kilted selects the locked ROS 2 wheel set.
DISTRO ?= jazzy
VENV ?= .venv$(if $(filter-out jazzy,$(DISTRO)),-$(DISTRO))
PYTHON ?= python3
BIN := $(VENV)/bin
# DDS discovery stays on this machine; every ROS process inherits this.
export ROS_AUTOMATIC_DISCOVERY_RANGE := LOCALHOST
SOURCES := $(shell git ls-files -co --exclude-standard -- setup.py setup.cfg package.xml 'shearpiezo_ros/*' 'sim_node/*' 'config/*' 2>/dev/null)

# Parallel test workers (pytest-xdist); each test file gets a ROS domain and a /dev/shm of its
# own (test/conftest.py). Three on these two cores: the live tier in about 450 s against 520
# on two. Three had failed on participants that heard nothing until the files' /dev/shm were
# their own: Fast DDS numbers its shared-memory ports across all domains (README.md).
TEST_WORKERS ?= 3

.PHONY: demo test check install lock bench clean

# On the rig loop: the lockstep graph's samples bit for bit, in a quarter of the time.
demo: $(VENV)/.installed
	$(BIN)/shearpiezo demo --loop

# pytest caches its rewritten test modules as bytecode: with PYTHONDONTWRITEBYTECODE set (as
# some shells and CI images do) each worker of each stage rewrote all of them again (~5 s).
# xdist would hand out the files by their count of tests; test/harness/order.py's order is
# by measured time (--no-loadscope-reorder keeps it).
PYTEST := PYTHONDONTWRITEBYTECODE= $(BIN)/python -m pytest -p no:cacheprovider --dist loadfile --no-loadscope-reorder

# The whole suite: what CI runs and the README's test command. The fast tier first (a
# broken core fails within a minute), then the live tier; each test runs once.
test: check
	$(PYTEST) -n $(TEST_WORKERS) -m live $(PYTEST_ARGS)

# The fast tier for the edit-test loop: unit and property tests, no live graph, no
# installed executable (under a minute).
check: $(VENV)/.installed
	$(PYTEST) -n $(TEST_WORKERS) -m 'not live' $(PYTEST_ARGS)

install: $(VENV)/.installed

# The ROS wheels and every other dependency at exact pins; then this package itself,
# non-editable so that data_files (config/, package.xml, the ament index) land under share/.
$(VENV)/.deps: lock/$(DISTRO).txt
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --disable-pip-version-check -q -r lock/$(DISTRO).txt
	touch $@

$(VENV)/.installed: $(VENV)/.deps $(SOURCES)
	$(BIN)/pip install --disable-pip-version-check -q --no-deps --no-build-isolation --force-reinstall .
	touch $@

# Re-pin after editing lock/$(DISTRO).in: a scratch venv, then exact versions of what pip installed.
lock:
	rm -rf .venv-lock && $(PYTHON) -m venv .venv-lock
	.venv-lock/bin/pip install -q -r lock/$(DISTRO).in
	.venv-lock/bin/python lock/freeze.py > lock/$(DISTRO).txt
	rm -rf .venv-lock

bench: $(VENV)/.installed
	for script in bench/bench_*.py; do $(BIN)/python $$script || exit 1; done

clean:
	rm -rf .venv .venv-* build install log
