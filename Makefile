# Set-up and everyday targets. `make demo` and `make test` work on a fresh clone.
PYTHON ?= python3
VENV ?= .venv
PY := $(VENV)/bin/python
PIP := $(VENV)/bin/pip
STAMP := $(VENV)/.installed
DEMO ?= runs/demo

.PHONY: venv install demo test lint bench clean

venv: $(STAMP)

$(STAMP): pyproject.toml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PIP) install -q --upgrade pip
	$(PIP) install -q -e ".[dev]"
	touch $(STAMP)

install: $(STAMP)

demo: $(STAMP)
	$(VENV)/bin/wtkit gen-data --out $(DEMO)/data --num-images 48 --seed 0 --workers 2 --resolution 320x240 --overwrite
	@echo "demo dataset: $(DEMO)/data (preview: $(DEMO)/data/preview.jpg)"

test: $(STAMP)
	$(PY) -m pytest -q tests

lint: $(STAMP)
	$(VENV)/bin/ruff check wtkit tests benchmarks

bench: $(STAMP)
	$(PY) benchmarks/bench_gen.py

clean:
	rm -rf runs $(VENV) .pytest_cache
