# muralist: build, test, demo and benchmarks.
#   make demo    plan the example mural, render its previews and fly its first flight in the simulator
#   make test    everything CI runs: format, lints, unit and end-to-end tests
#   make bench   benchmarks, side by side with peer tools; figures go in docs/benchmarks.md

CARGO ?= cargo
PYTHON ?= python3
VENV_TEST := .venv-test
VENV_BENCH := .venv-bench
BIN := $(CURDIR)/target/release

.PHONY: all build install test lint doc demo bench clean

all: build

build:
	$(CARGO) build --release --bins

install:
	$(CARGO) install --path .

lint:
	$(CARGO) fmt --check
	$(CARGO) clippy --all-targets -- -D warnings

# API docs, warnings as errors. Not part of `make test`: on a fresh target directory, right after
# clippy, cargo 1.95 has been seen to cache a failed rustc probe and abort `cargo doc`.
doc:
	RUSTDOCFLAGS="-D warnings" $(CARGO) doc --no-deps --quiet

# Python tools the tests drive (a real MAVLink ground station), in a private virtual environment.
# pip retries a dropped download (PIP_FLAGS); MAVProxy goes in without its GUI dependencies.
PIP_FLAGS := --quiet --disable-pip-version-check --retries 10 --timeout 60 --no-cache-dir
$(VENV_TEST)/ready: tests/requirements.txt tests/requirements-mavproxy.txt
	$(PYTHON) -m venv $(VENV_TEST)
	$(VENV_TEST)/bin/pip install $(PIP_FLAGS) -r tests/requirements.txt
	$(VENV_TEST)/bin/pip install $(PIP_FLAGS) --no-deps -r tests/requirements-mavproxy.txt
	touch $@

test: lint $(VENV_TEST)/ready
	MURALIST_TEST_PYTHON=$(CURDIR)/$(VENV_TEST)/bin/python $(CARGO) test

demo: build
	$(MAKE) -C examples BIN=$(BIN) demo

# Peer tools (vpype, OpenCV) for side-by-side benchmarks.
$(VENV_BENCH)/ready: benches/requirements.txt
	$(PYTHON) -m venv $(VENV_BENCH)
	$(VENV_BENCH)/bin/pip install $(PIP_FLAGS) -r benches/requirements.txt
	touch $@

bench: build $(VENV_BENCH)/ready
	VPYPE=$(CURDIR)/$(VENV_BENCH)/bin/vpype MURALIST_BENCH_PYTHON=$(CURDIR)/$(VENV_BENCH)/bin/python $(CARGO) bench

clean:
	$(CARGO) clean
	rm -rf $(VENV_TEST) $(VENV_BENCH) out
	$(MAKE) -C examples clean
