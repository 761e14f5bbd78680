# The README's two commands. Each creates .venv (if needed), installs shoal into it, and runs.
PYTHON ?= python3
VENV   ?= .venv
BIN     = $(VENV)/bin

.PHONY: run test bench lint mutate readme-figure

$(BIN)/.installed: pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[dev]'
	$(BIN)/shoal compile
	touch $@

run: $(BIN)/.installed          ## the paper's Case 2, one OS process per AUV over Zenoh, figures in runs/
	$(BIN)/shoal run case2

test: $(BIN)/.installed         ## the test suite (about 13 minutes on 2 cores)
	$(BIN)/pytest -q

readme-figure: $(BIN)/.installed  ## the README's figure, docs/figures/readme_case2.png, from a fresh Case 2 run
	rm -rf runs/readme-case2
	$(BIN)/shoal run case2 -q -o runs/readme-case2
	$(BIN)/python docs/figures/readme_case2.py runs/readme-case2

bench: $(BIN)/.installed        ## benchmarks (not tests); results go into BENCHMARKS.md
	$(BIN)/python bench/bench_step.py
	$(BIN)/python bench/bench_fractional.py
	$(BIN)/python bench/bench_distributed.py

mutate: $(BIN)/.installed       ## mutation check (bench/mutations.py), non-zero if a mutant survives (BENCHMARKS.md §18)
	$(BIN)/python bench/mutations.py

lint: $(BIN)/.installed
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .
	$(BIN)/mypy vehicle channel coordinator shoal
