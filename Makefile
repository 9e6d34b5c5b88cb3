# The two commands of the README:  `make lab`  and  `make test`.
PY := .venv/bin/python
.PHONY: lab test setup setup-test lint

setup:
	bash scripts/setup.sh

setup-test:
	bash scripts/setup.sh --test

lab: setup
	$(PY) -m backend.cli serve --device sim

test: setup-test
	bash scripts/test.sh
