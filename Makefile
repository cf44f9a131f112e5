# The two commands a newcomer needs:  `make run`  and  `make test`.
PY ?= python3.11
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: install run test test-slow faults browser lint typecheck unit integration bench clean simulate-picture

$(STAMP): requirements.lock requirements-dev.lock pyproject.toml
	@test -x $(BIN)/python || $(PY) -m venv $(VENV) || python3 -m venv $(VENV)
	$(BIN)/pip install -q --upgrade pip
	$(BIN)/pip install -q -r requirements-dev.lock
	$(BIN)/pip install -q --no-deps -e .
	@touch $(STAMP)

install: $(STAMP)

## main job: the whole pipeline on a simulated scenario, embedded router
run: $(STAMP)
	$(BIN)/anytimefusion up --preset set1 --until-done

## the test suite: lint, types, unit, integration, deploy and browser tests
## (the unit tests run in-process on every core; then the rest, which start processes, one by one)
test: $(STAMP) browser lint typecheck
	PATH="$(abspath $(BIN)):$$PATH" $(BIN)/python -m pytest -q -p no:cacheprovider -m "not slow" -n auto tests/unit
	PATH="$(abspath $(BIN)):$$PATH" $(BIN)/python -m pytest -q -p no:cacheprovider -m "not slow" --ignore=tests/unit

## the longer runs (fault campaigns, fuzzing and load, commissioning, full presets)
test-slow: $(STAMP)
	PATH="$(abspath $(BIN)):$$PATH" $(BIN)/python -m pytest -q -p no:cacheprovider -m slow

## the fault-injection suite alone, bounded and long campaigns (kill -9, router restart, fuzz)
faults: $(STAMP)
	PATH="$(abspath $(BIN)):$$PATH" $(BIN)/python -m pytest -q -s -p no:cacheprovider tests/faults

## Debian's chromium for the browser test (skips politely where apt is not usable)
browser:
	@bash tests/browser/install-chromium.sh

lint: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .
	$(BIN)/lint-imports

typecheck: $(STAMP)
	$(BIN)/mypy

unit: $(STAMP)
	$(BIN)/python -m pytest -q tests/unit

integration: $(STAMP)
	$(BIN)/python -m pytest -q tests/integration

bench: $(STAMP)
	$(BIN)/anytimefusion bench

clean:
	rm -rf $(VENV) build *.egg-info .mypy_cache .ruff_cache .pytest_cache
