# capsulekit: `make demo` sets up and runs the default example, `make test` sets up and runs the tests.
PYTHON ?= python3
VENV   ?= .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.capsulekit-installed
DEMO_OUT ?= demo-output

.PHONY: setup demo test validate clean

$(STAMP): pyproject.toml plugins/capsulekit-yeoh/pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[test]' -e plugins/capsulekit-yeoh
	touch $@

setup: $(STAMP)

demo: $(STAMP)
	$(PY) examples/membrane_inflation.py --out $(DEMO_OUT)

test: $(STAMP)
	$(PY) -m pytest -q

clean:
	rm -rf $(VENV) $(DEMO_OUT) .pytest_cache
