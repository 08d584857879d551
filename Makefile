# The two commands: `make demo` and `make test`. Both create .venv on first use.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed
TEST_STAMP := $(VENV)/.installed-test
OUT ?= out

.PHONY: demo test bench docs gallery clean node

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
