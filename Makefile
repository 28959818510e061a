# Two commands set everything up on a fresh machine: `make run` and `make test`. Both install
# manipctl with every extra (`pip install manipctl` alone is the lean core: see pyproject.toml).
VENV   ?= .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed-stamp

.PHONY: install run test fuzz lint docs bench clean

$(STAMP): pyproject.toml
	@test -x $(PY) || python3 -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q -e ".[all]"
	@touch $(STAMP)

install: $(STAMP)

# The paper's study on the embedded default scenario: every controller on the letter's
# Section IV, the gamma study of Figs. 9-10, and the claim-by-claim report, for the printed
# and the Euler-Lagrange two-link models (writes runs/paper-compare-<timestamp>/), with the
# shipped tuning run's fronts (`manipctl tune paper --fronts`: read, not re-tuned).
TUNING := src/manipctl/scenarios/paper-tuning.json
run: $(STAMP)
	$(VENV)/bin/manipctl compare paper --models printed,lagrange --tuning $(TUNING)

# ruff, then the import rule (pyproject.toml's [tool.importlinter] contracts)
lint: $(STAMP)
	$(VENV)/bin/ruff check src tests benchmarks examples
	$(VENV)/bin/lint-imports

# The documentation site (build/site/): strict, so a broken link or reference fails it.
docs: $(STAMP)
	NO_MKDOCS_2_WARNING=1 $(VENV)/bin/mkdocs build --strict --quiet

test: $(STAMP) lint docs
	$(PY) -m pytest -q

# The long run of the property-based tests: random mutations of the shipped scenarios, each a
# run that completes (figures written) or one ConfigError line (tests/test_fuzz.py); generated
# user laws and random policy arguments (tests/test_fuzz_laws.py). `make test` runs a short,
# fixed profile of them. FUZZ_EXAMPLES=N for more or fewer.
FUZZ_EXAMPLES ?= 2000
fuzz: $(STAMP)
	MANIPCTL_FUZZ_EXAMPLES=$(FUZZ_EXAMPLES) MANIPCTL_FUZZ_FIGURES=1 $(PY) -m pytest -q tests/test_fuzz.py tests/test_fuzz_laws.py

bench: $(STAMP)
	$(PY) benchmarks/bench_paper_loop.py --numpy-horizon 0.2
	$(PY) benchmarks/bench_floor.py
	$(PY) benchmarks/bench_urdf_loop.py panda
	$(PY) benchmarks/bench_montecarlo.py --runs 200
	$(PY) benchmarks/bench_cli.py

clean:
	rm -rf runs studies build/site .pytest_cache .ruff_cache .import_linter_cache
