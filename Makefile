# The two commands of the quick start; both bootstrap .venv themselves.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
EXTRAS := $(VENV)/.extras
PLAN ?= deployments/thesis_camera.yaml
OUT ?= out

.PHONY: run test test-fast lint bench fuzz extras clean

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

# byte-compiled once here: where PYTHONDONTWRITEBYTECODE is set (CI images often set it),
# every process of a launch would compile the package again (a fifth of its start-up)
COMPILE := $(BIN)/python -m compileall -q zccm algorithms components interfaces sim tests tools

run: $(STAMP)
	@$(COMPILE)
	$(BIN)/zccm launch $(PLAN) --out $(OUT)

# the suite in parallel (pytest-xdist): most tests wait on processes and the network, so
# five workers keep two cores busy; six made the lockstep launches wait longer for their
# processes than they gained (a clean clone: 4 min 18 s on five, 4 min 53 s to 5 min 30 s on
# six, docs/results.md); every test has its own domain port and folders. The
# whole experiments run one after another on one worker, and the tests on a wall-clock
# robot link on another (xdist groups, tests/conftest.py); every other test is handed out
# alone, so the long ones never queue behind each other. One BLAS thread per process:
# OpenBLAS's threads spin while they wait, which doubles the CPU time of a fit when the
# workers and their launches share two cores.
JOBS ?= 5
PYTEST := OPENBLAS_NUM_THREADS=1 OMP_NUM_THREADS=1 MKL_NUM_THREADS=1 $(BIN)/python -m pytest \
	-n $(JOBS) --dist loadgroup

# the type check beside the suite: it takes one core for half a minute without its cache
test: $(STAMP)
	@$(COMPILE)
	$(BIN)/ruff check .
	$(BIN)/python tools/typecheck.py & types=$$!; $(PYTEST); tests=$$?; \
		wait $$types; checked=$$?; exit $$(( tests || checked ))

# the same without the whole experiments launched end to end (the `slow` marker)
test-fast: $(STAMP)
	@$(COMPILE)
	$(BIN)/ruff check .
	$(BIN)/python tools/typecheck.py
	$(PYTEST) -m "not slow"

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
