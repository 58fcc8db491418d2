# EIRL developer API. `make help` lists the targets.
SHELL := /bin/bash
PYTHON ?= python3
VENV ?= .venv
PY := $(VENV)/bin/python
PIP := $(PY) -m pip --disable-pip-version-check -q
OUT ?= eirl-out
CARGO_TEST_FLAGS ?= --workspace --exclude eirl-py
FUZZ_CASES ?= 20000

.PHONY: help demo test lint fmt rust-test bench-test build wheel ray venv stubtest pytest bare fuzz bench readme-numbers clean

help: ## list the targets
	@grep -E '^[a-z-]+:.*## ' $(MAKEFILE_LIST) | awk -F':.*## ' '{printf "  make %-10s %s\n", $$1, $$2}'

demo: build ## set up and run the whole pipeline on the built-in 8x8 map (no torch needed)
	$(VENV)/bin/eirl demo --out $(OUT)

test: lint rust-test bench-test wheel ray stubtest pytest bare ## everything CI checks: fmt, clippy, cargo tests, benches once, wheel, stubs, pytest, bare install

lint: venv ## rustfmt --check, clippy -D warnings, ruff check and ruff format --check
	cargo fmt --all --check
	cargo clippy --workspace --all-targets -- -D warnings
	$(VENV)/bin/ruff check python tests benches scripts
	$(VENV)/bin/ruff format --check python tests benches scripts

fmt: venv ## format the Rust and the Python code
	cargo fmt --all
	$(VENV)/bin/ruff format python tests benches scripts

rust-test: ## cargo tests with doctests
	cargo test $(CARGO_TEST_FLAGS)

bench-test: ## run every criterion bench once, as a test
	cargo test -p eirl-benches --benches

venv: $(VENV)/.ok
$(VENV)/.ok: pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PIP) install "maturin>=1.9.4,<2" "ruff>=0.6,<1"
	touch $@

build: venv ## build the release wheel and install it with its dependencies (no extras) into .venv
	rm -rf dist
	$(VENV)/bin/maturin build --release --out dist -q
	$(PIP) install --force-reinstall --no-deps dist/eirl-*.whl
	$(PIP) install "$$(ls dist/eirl-*.whl)"

wheel: build ## the release wheel with the train, gym, test, stream and live extras in .venv
	$(PIP) install "$$(ls dist/eirl-*.whl)[train,gym,test,stream,live]"

ray: wheel ## add the ray extra (for train-decoder --executor ray and its tests) to .venv
	$(PIP) install "$$(ls dist/eirl-*.whl)[ray]"

stubtest: ## check the hand-written .pyi stubs against the built module
	$(PY) -m mypy.stubtest eirl._eirl --allowlist python/stubtest-allowlist.txt

pytest: ## the Python test suite (no test collected is a failure)
	cd tests && ../$(PY) -m pytest -q -p no:cacheprovider .

bare: build ## the wheel in a fresh venv without extras: eirl demo from an empty folder decodes real EEG, writes figures
	$(PYTHON) tests/bare_install.py "$$(ls dist/eirl-*.whl)"

fuzz: wheel ## fuzz the map parser, MCAP reader and model loader longer (FUZZ_CASES cases each)
	@start=$$(date +%s); \
	EIRL_FUZZ_CASES=$(FUZZ_CASES) cargo test --release -p eirl-gridworld -p eirl-irl -p eirl-graph --test fuzz && \
	cd tests && EIRL_HYPOTHESIS_EXAMPLES=$$(( $(FUZZ_CASES) / 10 )) ../$(PY) -m pytest -q -p no:cacheprovider test_properties.py && \
	echo "make fuzz: $(FUZZ_CASES) proptest cases per Rust target, $$(( $(FUZZ_CASES) / 10 )) hypothesis examples per test, $$(( $$(date +%s) - start )) s"

bench: ## criterion benches and the Python comparison benchmarks
	cargo bench -p eirl-benches
	$(PY) benches/python/bench_env.py

readme-numbers: build ## rerun eirl demo for every figure the README quotes into docs/readme_numbers.json
	$(PY) scripts/readme_numbers.py

clean: ## remove build outputs
	cargo clean
	rm -rf dist $(VENV) $(OUT)
