# capsulekit: `make demo` sets up and runs the default case (square channel, NH, a/ℓ = 1.05, Ca = 0.05,
# 2562 nodes, to steady state, every output), then the inverse analysis of the example population
# (18 simulated NH capsules in a tube, fitted with NH and with SK); `make test` sets up and runs the tests.
PYTHON ?= python3
VENV   ?= .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.capsulekit-installed
DEMO_OUT ?= demo-output
DEMO_ARGS ?=
DEMO_INVERSE_ARGS ?= --contours examples/inverse/contours

.PHONY: setup demo test validate clean

$(STAMP): pyproject.toml plugins/capsulekit-yeoh/pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[test]' -e plugins/capsulekit-yeoh
	touch $@

setup: $(STAMP)

demo: $(STAMP)
	$(VENV)/bin/capsulekit simulate --overwrite --out $(DEMO_OUT) $(DEMO_ARGS)
	$(VENV)/bin/capsulekit infer examples/inverse/measurements_nh.csv --law nh --law sk \
		--out $(DEMO_OUT)/inverse $(DEMO_INVERSE_ARGS)

# Two pytest workers on the two cores, each with one numba and BLAS thread (the suite is mostly serial
# Python and subprocesses between kernels): 8 minutes here instead of 14 in one process.
test: $(STAMP)
	$(VENV)/bin/ruff check capsulekit tests examples benchmarks plugins
	$(VENV)/bin/mypy
	NUMBA_NUM_THREADS=1 OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 MKL_NUM_THREADS=1 $(PY) -m pytest -q -n 2

clean:
	rm -rf $(VENV) $(DEMO_OUT) .pytest_cache
