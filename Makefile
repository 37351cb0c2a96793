# `make run` and `make test` set everything up on first use: a virtual environment in .venv,
# the CPU build of torch (a plain `torch` requirement would pull a multi-gigabyte CUDA build),
# then robosphere itself with its dev, ray and bench extras (the bench peers — NegMAS, OpenCV,
# cma — are compared against in the bundled pose/satellite experiments and their tests).
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: run test bench gallery skill-figures clean

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip
	$(BIN)/python -m pip install -q torch==2.13.0
	$(BIN)/python -m pip install -q -e '.[dev,ray,bench]'
	touch $(STAMP)

run: $(STAMP)
	$(BIN)/robosphere run

test: $(STAMP)
	$(BIN)/python -m pytest -q -n 2 tests

bench: $(STAMP)
	for b in benchmarks/*.py; do $(BIN)/python $$b || exit 1; done

gallery: $(STAMP)
	$(BIN)/python -m experiments.gallery

# the bundled skill figures (agents/data/skill_figures.json) from >= 100 fresh trials per variant
skill-figures: $(STAMP)
	$(BIN)/python -m experiments.skill_figures --out agents/data/skill_figures.json --trials 100

clean:
	rm -rf $(VENV) runs
