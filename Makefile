# vhdrake — two commands do all set-up: `make demo` and `make test`.
PYTHON ?= python3.11
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed

.PHONY: venv test demo bench lint clean chromium browser-test

venv: $(STAMP)

$(STAMP): pyproject.toml setup.py
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[dev,bench]'
	touch $(STAMP)

test: lint
	$(PY) -m pytest -n 2 --timeout 600 -q

# The browser tests (tests/test_browser.py, marker `browser`): Debian's headless Chromium loads
# every Meshcat app's page; `make test` runs them too when Chromium is there, skips them if not.
chromium:
	@command -v chromium >/dev/null 2>&1 || command -v chromium-browser >/dev/null 2>&1 || \
	  { echo "installing Debian's chromium for the browser tests"; \
	    apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium >/dev/null; }

browser-test: venv chromium
	$(PY) -m pytest -m browser --timeout 600 -q

demo: venv
	$(PY) apps/grasp.py --priors

bench: venv
	mkdir -p results
	$(PY) apps/bench_gpis.py --json results/bench_gpis.json
	$(PY) apps/bench_reconstruction.py --json results/bench_reconstruction.json
	$(PY) apps/bench_station.py --json results/bench_station.json
	$(PY) apps/bench_fusion.py --json results/bench_fusion.json
	$(PY) apps/bench_perception.py --json results/bench_perception.json

lint: venv
	$(VENV)/bin/lint-imports --no-cache
	$(VENV)/bin/ruff check .
	$(VENV)/bin/ruff format --check .

clean:
	rm -rf $(VENV) .pytest_cache
