# The two commands of the README:  `make lab`  and  `make test`.
PY := .venv/bin/python
.PHONY: lab test setup setup-test lint firmware compiled

setup:
	bash scripts/setup.sh

setup-test:
	bash scripts/setup.sh --test

lab: setup
	$(PY) -m backend.cli serve --device sim

test: firmware
	bash scripts/test.sh

# The reference firmware: the host library (Python side) and the STM32F405 ELF
# (firmware/build/stm32f4/crepitus.elf), plus the QEMU build (firmware/build/qemu/).
firmware: setup-test
	$(MAKE) -C firmware all

# The compiled control path (backend/compiled.py), rebuilt when a source it was built from changed.
compiled:
	$(PY) scripts/build_compiled.py
