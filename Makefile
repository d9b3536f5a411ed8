# Quick start: `make run` (the main job), `make test` (the whole suite) and `make docs` (the site).
# Each creates its own virtual environment in .venv on first use.
PYTHON ?= python3
VENV ?= .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.squidflow-installed
OUT ?= results

.PHONY: run test docs bench clean browser

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e ".[test]"
	touch $(STAMP)

run: $(STAMP)
	$(BIN)/squidflow reproduce --scale quick --preset paper --out $(OUT)

# The browser tests (tests/test_explore.py) need Debian's chromium and chromedriver:
# installed here when missing and apt-get can be used (root).
browser:
	@if ! command -v chromium >/dev/null 2>&1 || ! command -v chromedriver >/dev/null 2>&1; then \
	  if command -v apt-get >/dev/null 2>&1 && [ "$$(id -u)" = 0 ]; then \
	    echo "installing chromium and chromium-driver for the browser tests"; \
	    apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium chromium-driver; \
	  else \
	    echo "warning: chromium/chromedriver not found and apt-get cannot be used: the browser tests will fail" \
	         "(install chromium and chromium-driver, or set SQUIDFLOW_SKIP_BROWSER_TESTS=1)"; \
	  fi; \
	fi

# lint-imports: the import contract of pyproject.toml (docs/architecture.md)
# The suite runs on TEST_WORKERS processes (pytest-xdist), each test file on one of them
# (its module fixtures are built once); TEST_WORKERS=0 runs it in this process.
TEST_WORKERS ?= 2
test: $(STAMP) browser
	$(BIN)/lint-imports --no-cache --no-logo
	$(BIN)/python -m pytest -n $(TEST_WORKERS) --dist loadfile --no-loadscope-reorder

# The documentation site (mkdocs.yml) into site/; tests/test_docs.py builds it with --strict.
docs: $(STAMP)
	SQUIDFLOW_DOCS_EXECUTE=true NO_MKDOCS_2_WARNING=1 $(BIN)/mkdocs build --strict --site-dir site

bench: $(STAMP)
	$(BIN)/python benchmarks/bench_mrs.py
	$(BIN)/python benchmarks/bench_transport.py

clean:
	rm -rf $(VENV) $(OUT) site
