# The two entry points of the README: `make reproduce` and `make test`.
# Both set up a local virtual environment (.venv) with the package built in release mode.

PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
OUT    ?= results/seed

.PHONY: setup reproduce test test-rust test-python test-install lint bench fuzz soak clean

setup:
	@test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	@$(BIN)/python -m pip install -q --upgrade pip
	@$(BIN)/python -m pip install -q -e '.[test]'

reproduce: setup
	$(BIN)/visrhc reproduce seed --out $(OUT) --force

lint: setup
	cargo fmt --all --check
	cargo clippy --workspace --all-targets --release -- -D warnings
	RUSTDOCFLAGS="-D warnings" cargo doc --no-deps -p visrhc-core
	$(BIN)/ruff check python tests

test-rust:
	cargo test --workspace --release

test-python: setup
	$(BIN)/python -m pytest -q

# A wheel installed into a scratch venv, run from outside the checkout (shipped scenarios).
test-install: setup
	.ci/install-check

test: lint test-rust test-python test-install

# The large share of the property-based fuzzing (not in CI's time budget) and the soak:
# hypothesis, 5 properties x 20 000 examples of the scenario reader, checks and --vary specs,
# and proptest, 100 000 cases of the core's reader; the typed array reader, 200 cases per array field
# of every shipped scenario (proptest) and 20 000 examples over them and the campaign arrays.
fuzz: setup soak
	VISRHC_FUZZ_EXAMPLES=20000 $(BIN)/python -m pytest -q tests/test_fuzz_scenario.py tests/test_fuzz_arrays.py
	VISRHC_FUZZ_CASES=100000 cargo test -p visrhc-core --release --test scenario_fuzz
	VISRHC_FUZZ_CASES=200 cargo test -p visrhc-core --release --test array_fields

soak:
	cargo test -p visrhc-core --release --test closed_loop -- --ignored soak_one_simulated_hour --nocapture

bench: setup
	cargo bench -p visrhc-core
	$(BIN)/visrhc bench

clean:
	rm -rf $(VENV) target results
