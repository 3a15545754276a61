# gelcollapse: the two commands of the README, and helpers.
OUT ?= results/default

.PHONY: deps build run test lint clean

deps:
	@scripts/install-deps.sh

build: deps
	cargo build --release

## run: install what is missing, build, and run the default case (phi0 = 0.25, U = 30, N = 1000, t = 4 t_s)
run: build
	./target/release/gelcollapse run --out $(OUT)

## test: the whole test suite (what CI runs)
test: deps
	cargo test --all-targets
	cargo test --doc

lint:
	cargo fmt --all -- --check
	cargo clippy --all-targets -- -D warnings

clean:
	cargo clean
