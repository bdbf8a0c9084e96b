PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin

.PHONY: venv test demo lint clean bench bench-quick bench-determinism reproduce corpus corpus-held-out

venv: $(BIN)/radarplan

$(BIN)/radarplan: pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip install --quiet -e '.[dev]'
	@touch $@

test: venv
	$(BIN)/pytest -q

demo: venv
	$(BIN)/radarplan solve scenarios/paper_scenario1.yaml -o out/paper_scenario1

lint: venv
	$(BIN)/ruff check radarplan tests examples benchmarks

clean:
	rm -rf $(VENV) build *.egg-info

bench: venv
	$(BIN)/python benchmarks/run.py
	$(BIN)/python benchmarks/figure.py
	$(BIN)/python benchmarks/popup.py
	$(BIN)/python benchmarks/corridors.py
	$(BIN)/python benchmarks/exposures.py
	$(BIN)/python benchmarks/peak_free_source.py
	$(BIN)/python benchmarks/sites.py
	$(BIN)/python benchmarks/determinism.py

bench-quick: venv
	$(BIN)/python benchmarks/run.py --quick
	$(BIN)/python benchmarks/figure.py

# The same commands quiet and under load: identical plans? (about 10 minutes)
bench-determinism: venv
	$(BIN)/python benchmarks/determinism.py

# The generated robustness corpus, each scenario within its planning budget (long).
corpus: venv
	$(BIN)/python benchmarks/corpus.py --count 40 --budget-s 180 --jobs 1

# The held-out set: every kind, a seed never run while the planner is tuned; reported
# beside the tuning set in docs/robustness.md, never tuned on (long).
corpus-held-out: venv
	$(BIN)/python benchmarks/corpus.py --count 112 --kinds all --seed 7077 --budget-s 120 --jobs 1 --held-out --out out/corpus-held-out

# Every run of docs/reproduction.md (long: Scenario 2 included), then the paper's claims.
reproduce: venv
	$(BIN)/python docs/reproduce.py
	$(BIN)/pytest -q -m slow tests/test_reproduction.py
