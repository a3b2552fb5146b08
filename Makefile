# Roboy SoC: every target installs what it needs first (scripts/setup.sh is idempotent).
PY := .venv/bin/python
SETUP := bash scripts/setup.sh

.PHONY: setup sim test bench build estimate clean

setup:
	@$(SETUP)

# The built-in demo: build the Verilator SoC, boot the firmware, run console commands.
sim: setup
	$(PY) -m soc demo

test: setup
	$(PY) -m pytest -q tests

# Benchmarks print `BENCH <name> <value> <unit>` lines; not part of `make test`.
bench: setup
	@for b in bench/*.py; do $(PY) $$b || exit 1; done

# DE10-Nano: Quartus project + firmware (stops before synthesis when Quartus is absent).
build: setup
	$(PY) -m soc build --target de10nano --estimate

clean:
	rm -rf build
