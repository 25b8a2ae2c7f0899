# The two commands of the README: `make demo` runs the main job, `make test` runs the tests.
# Both do their own set-up first (scripts/setup.sh, idempotent).

CARGO ?= cargo
REPORT ?= bench-report
DEMO ?= demo-out

.PHONY: setup demo bench test lint

setup:
	@scripts/setup.sh

# The main job: a whole reconstruction on the virtual workcell (calibration from images, 10
# fragments of a handwritten letter with medium damage, placed by the robot and checked by
# camera); pictures, placements and calibration in $(DEMO)/.
demo: setup
	$(CARGO) build --release -p folio -p folio-projector
	./target/release/folio demo --out $(DEMO)

# The full robustness benchmark on the bundled reference documents (13 pages, 4 damage levels,
# both experiments, 3 fragments each).
bench: setup
	$(CARGO) build --release -p folio
	./target/release/folio bench --out $(REPORT)

test: setup
	$(CARGO) test --workspace

lint: setup
	$(CARGO) fmt --all -- --check
	$(CARGO) clippy --workspace --all-targets -- -D warnings
