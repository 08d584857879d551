# The two commands: `make demo` and `make test`. Both create .venv on first use.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed
TEST_STAMP := $(VENV)/.installed-test
OUT ?= out

.PHONY: demo test bench docs gallery clean node blender-check

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q -e .
	touch $@

$(TEST_STAMP): $(STAMP)
	$(PY) -m pip install -q -e ".[test,usd]"
	touch $@

# npm packages the tests use (the Khronos glTF validator); skipped cleanly if npm is absent.
node_modules/.installed: package.json
	@if command -v npm >/dev/null 2>&1; then npm install --no-audit --no-fund --silent && touch $@; \
	else echo "npm not found: glTF validator tests will be skipped"; fi

node: node_modules/.installed

demo: $(STAMP)
	$(VENV)/bin/pdeanim demo -o $(OUT) --force

test: $(TEST_STAMP) node
	$(PY) -m pytest -q

bench: $(STAMP)
	@for b in benchmarks/bench_*.py; do echo "== $$b"; $(PY) $$b || exit 1; done

DOCS_STAMP := $(VENV)/.installed-docs
$(DOCS_STAMP): $(STAMP)
	$(PY) -m pip install -q -e ".[docs]"
	touch $@

docs: $(DOCS_STAMP)
	$(VENV)/bin/mkdocs build
	@echo "docs written to site/index.html"

clean:
	rm -rf $(VENV) node_modules $(OUT) .pytest_cache

gallery: $(STAMP)
	$(PY) tools/make_gallery.py

# Blender as a Python module (bpy 5.0.1: cp311 wheels only, pins numpy<2) in its own venv.
PYTHON311 ?= python3.11
BLENDER_VENV ?= .venv-blender
BLENDER_PY := $(BLENDER_VENV)/bin/python
BLENDER_STAMP := $(BLENDER_VENV)/.installed

$(BLENDER_STAMP):
	@command -v $(PYTHON311) >/dev/null 2>&1 || { echo "blender-check needs $(PYTHON311): bpy 5.0.1 has only Python 3.11 wheels"; exit 1; }
	$(PYTHON311) -m venv $(BLENDER_VENV)
	$(BLENDER_PY) -m pip install -q "bpy==5.0.1"
	touch $@

.PHONY: blender-check
blender-check: $(TEST_STAMP) $(BLENDER_STAMP)
	PDEANIM_BLENDER_PYTHON=$(abspath $(BLENDER_PY)) $(PY) -m pytest -q -rs tests/test_blender_check.py tests/test_io_blender.py
