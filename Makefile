# Two commands on a fresh machine:  `make demo` (main job) and `make test` (test suite).
# Both create .venv and install the pinned requirements on first use.
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
OUT ?= out/demo

.PHONY: venv demo test test-realtime lint bench clean

$(STAMP): requirements.txt setup.py
	$(PY) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip install --quiet -r requirements.txt
	$(BIN)/pip install --quiet --no-deps -e .
	touch $(STAMP)

venv: $(STAMP)

demo: $(STAMP)
	$(BIN)/quad experiment config/experiments/paper000_step.yaml --variant baseline --variant aw_position --out $(OUT)

test: $(STAMP)
	$(BIN)/ruff check quad_control quad_sim test
	$(BIN)/python -m pytest -q -m "not realtime" test

# Tests whose outcome depends on the machine's speed (realtime mode at real-time factor 1).
test-realtime: $(STAMP)
	$(BIN)/python -m pytest -q -m realtime test

bench: $(STAMP)
	$(BIN)/quad bench --pipeline

clean:
	rm -rf build install log out .pytest_cache
