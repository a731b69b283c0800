# The two commands of the quick start; both bootstrap .venv themselves.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
EXTRAS := $(VENV)/.extras
PLAN ?= deployments/thesis_camera.yaml
OUT ?= out

.PHONY: run test lint bench fuzz extras clean

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip

$(STAMP): pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install --quiet -e '.[test]'
	touch $(STAMP)

# the optional extras (PPO baselines, the live view): torch's CPU build first, or pip
# would pull the multi-GB CUDA one
$(EXTRAS): $(STAMP)
	$(BIN)/python -m pip install --quiet torch==2.13.0
	$(BIN)/python -m pip install --quiet -e '.[test,baselines,view]'
	touch $(EXTRAS)

extras: $(EXTRAS)

run: $(STAMP)
	$(BIN)/zccm launch $(PLAN) --out $(OUT)

test: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/python tools/typecheck.py
	$(BIN)/python -m pytest

# the loaders, a live recorder, damaged recordings and every option under a long fuzz run
# (make test runs a short one)
fuzz: $(STAMP)
	ZCCM_FUZZ_EXAMPLES=20000 $(BIN)/python -m pytest -q --timeout=0 --hypothesis-show-statistics \
		tests/zccm/deploy/test_fuzz.py tests/zccm/data/test_fuzz_recording.py \
		tests/zccm/cli/test_fuzz_options.py

lint: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/python tools/typecheck.py

bench: $(STAMP)
	$(BIN)/python tools/bench/transport.py
	$(BIN)/python tools/bench/launch_time.py
	$(BIN)/python tools/bench/detector.py
	$(BIN)/python tools/bench/recording.py

clean:
	rm -rf $(VENV) out build *.egg-info
