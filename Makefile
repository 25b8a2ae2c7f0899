# The two commands of the README: `make demo` runs the main job, `make test` runs the tests.
# Both do their own set-up first (scripts/setup.sh, idempotent).

CARGO ?= cargo
REPORT ?= bench-report

.PHONY: setup demo test lint

setup:
	@scripts/setup.sh

# The main job, until the virtual-workcell demo exists: the full robustness benchmark on the
# bundled reference documents (13 pages, 4 damage levels, both experiments, 3 fragments each).
demo: setup
	$(CARGO) build --release -p folio
	./target/release/folio bench --out $(REPORT)

test: setup
	$(CARGO) test --workspace

lint: setup
	$(CARGO) fmt --all -- --check
	$(CARGO) clippy --workspace --all-targets -- -D warnings
