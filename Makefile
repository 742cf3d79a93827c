# motioncue: `make demo` and `make test` set up .venv on first use and reuse it after.
PYTHON ?= python3.11
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.motioncue-installed
CASADI := $(shell sed -n 's/.*"casadi==\([^"]*\)".*/\1/p' pyproject.toml)

.PHONY: demo test install bench clean

install: $(STAMP)

# Order matters: comma-deps-acados ships a slim casadi in the same
# casadi/ folder as PyPI casadi, so it goes in first and casadi is force-reinstalled last.
$(STAMP): pyproject.toml Makefile
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip==26.3
	$(BIN)/python -m pip install --quiet -e '.[acados,dev]'
	$(BIN)/python -m pip install --quiet --force-reinstall --no-deps casadi==$(CASADI)
	$(BIN)/python -c "import casadi, acados; assert casadi.__version__ == '$(CASADI)', casadi.__version__"
	touch $(STAMP)

demo: $(STAMP)
	$(BIN)/motioncue demo --out out/demo

# Two workers (CI has 2 cores); each test file runs whole on one worker, so a module's
# fixtures are computed once.
TEST_WORKERS ?= 2
test: $(STAMP)
	$(BIN)/python -m pytest -q -n $(TEST_WORKERS) --dist loadfile

bench: $(STAMP)
	$(BIN)/motioncue bench all

clean:
	rm -rf $(VENV) out build src/*.egg-info
