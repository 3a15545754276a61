# gelcollapse: the two commands of the README, and helpers.
OUT ?= results/default

.PHONY: deps build run test python lint figures reproduce docs bench clean

deps:
	@scripts/install-deps.sh

build: deps
	cargo build --release

## run: install what is missing, build, and run the default case (phi0 = 0.25, U = 30, N = 1000, t = 4 t_s)
run: build
	./target/release/gelcollapse run --out $(OUT)

## test: the whole test suite (what CI runs): every Rust test, the SUNDIALS wrapper under valgrind,
## then the Python package's tests; all on one build of the dependencies (the test profile).
## The feature `comparisons` (Cargo.toml) adds the paths that tests and benches compare with.
test: deps
	cargo test --all-targets --features comparisons
	cargo test --doc --features comparisons
	RUSTDOCFLAGS="-D warnings" cargo doc --no-deps
	PROFILE=test FEATURES=comparisons scripts/valgrind-check.sh
	PROFILE=dev scripts/python-setup.sh
	GELCOLLAPSE_BIN=target/debug/gelcollapse python/.venv/bin/python -m pytest -q python/tests

## python: the Python package (python/) built and installed into python/.venv; use it with
## python/.venv/bin/python, or `pip install ./python` into an environment of your own
python: deps
	scripts/python-setup.sh

## figures: the paper's Figs. 1-3 (PNG, SVG, CSV) into results/figures
figures: build
	./target/release/gelcollapse figures --out results/figures

## reproduce: regenerate the claims table docs/reproduction.md (minutes)
reproduce: build
	./target/release/gelcollapse reproduce --out docs/reproduction.md

## docs: regenerate the command reference docs/reference.md (from the flags' definitions; a test
## fails when it is stale) and the API documentation (target/doc/gelcollapse/index.html)
docs: deps
	cargo run --quiet -- docs --out docs/reference.md
	RUSTDOCFLAGS="-D warnings" cargo doc --no-deps

## bench: criterion micro-benchmarks and the side-by-side comparison with numpy/scipy
## (writes bench/results.md; about 10 minutes; not run by CI)
bench: build
	test -x bench/peer/.venv/bin/python || bash bench/peer/setup.sh
	bench/peer/.venv/bin/python bench/run.py

lint:
	cargo fmt --all -- --check
	cargo clippy --all-targets -- -D warnings
	cargo clippy --all-targets --features comparisons -- -D warnings
	cargo clippy -p gelcollapse-python -- -D warnings

clean:
	cargo clean
