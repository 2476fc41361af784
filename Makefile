# Two entry points on a fresh machine: `make demo` (the main job on the embedded default) and `make test`.
PYTHON ?= python3
VENV ?= .venv
BIN := $(VENV)/bin
EXTRAS ?= simulator,grounder,reconstructor,planner,reasoner,segmenter,eval,gateway,client,rerun,dev
DEMO_DIR ?= out/demo

.PHONY: install demo test lint bench clean

$(VENV)/.installed: pyproject.toml constraints.txt scripts/bootstrap.sh
	VENV=$(VENV) EXTRAS=$(EXTRAS) PYTHON=$(PYTHON) scripts/bootstrap.sh

install: $(VENV)/.installed

demo: install
	$(BIN)/grow2 demo --out $(DEMO_DIR)
	$(BIN)/grow2 scene show $(DEMO_DIR)/scene

lint: install
	$(BIN)/ruff check .
	$(BIN)/lint-imports
	$(BIN)/ruff format --check services tests bench

test: install
	$(BIN)/ruff check .
	$(BIN)/lint-imports
	$(BIN)/python -m pytest -q

bench: install
	$(BIN)/python bench/render.py
	$(BIN)/python bench/grounding.py --quick
	$(BIN)/python bench/planning.py --quick
	$(BIN)/python bench/selection.py --quick

clean:
	rm -rf $(VENV) out .pytest_cache
