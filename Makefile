# The two entry points of the README: `make reproduce` and `make test`.
# Both set up a local virtual environment (.venv) with the package built in release mode.

PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
OUT    ?= results/seed

.PHONY: setup reproduce test test-rust test-python lint bench clean

setup:
	@test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	@$(BIN)/python -m pip install -q --upgrade pip
	@$(BIN)/python -m pip install -q -e '.[test]'

reproduce: setup
	$(BIN)/visrhc reproduce seed --out $(OUT)

lint: setup
	cargo fmt --all --check
	cargo clippy --workspace --all-targets --release -- -D warnings
	RUSTDOCFLAGS="-D warnings" cargo doc --no-deps -p visrhc-core
	$(BIN)/ruff check python tests

test-rust:
	cargo test --workspace --release

test-python: setup
	$(BIN)/python -m pytest -q

test: lint test-rust test-python

bench: setup
	cargo bench -p visrhc-core
	$(BIN)/visrhc bench

clean:
	rm -rf $(VENV) target results
