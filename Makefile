# Roboy SoC: every target installs what it needs first (scripts/setup.sh is idempotent).
PY := .venv/bin/python
# make test: test processes (pytest-xdist; tests/conftest.py says what runs together)
TEST_JOBS ?= 2
SETUP := bash scripts/setup.sh

.PHONY: setup sim test bench build estimate clean

setup:
	@$(SETUP)

# The whole system on the built-in scene (docs/system.md): virtual lighthouses and motor boards,
# the gateware's ESP/UDP and OOTX/UART streams, the live host tracker, a motor step.
sim: setup
	$(PY) -m soc demo

test: setup
	$(PY) -m pytest -q --durations=40 -n $(TEST_JOBS) --dist loadgroup tests

# Benchmarks print `BENCH <name> <value> <unit>` lines; a failing script does not stop the
# others (the failures are listed at the end). `make test` runs each with --smoke
# (tests/test_bench.py), so none can rot.
bench: setup
	@failed=; for b in bench/*.py; do $(PY) $$b || failed="$$failed $$b"; done; \
	if [ -n "$$failed" ]; then echo "bench: failed:$$failed" >&2; exit 1; fi

# DE10-Nano: Quartus project + firmware (stops before synthesis when Quartus is absent).
build: setup
	$(PY) -m soc build --target de10nano --estimate

clean:
	rm -rf build
