# HOIGPT-ROS. `make demo` runs the main job on the embedded default models;
# `make test` runs the whole test suite. Both set everything up first (idempotent).
SHELL := /bin/bash
ENV := source scripts/env.sh &&
PYTEST_ARGS ?=

.PHONY: setup demo test test-unit test-integration lint bench clean

setup:
	@bash scripts/setup.sh

demo: setup
	@$(ENV) bash scripts/demo.sh

test: setup
	@$(ENV) python -m pytest -p no:cacheprovider $(PYTEST_ARGS)

test-unit: setup
	@$(ENV) python -m pytest -p no:cacheprovider -m "unit or lint" $(PYTEST_ARGS)

test-integration: setup
	@$(ENV) python -m pytest -p no:cacheprovider -m "integration or launch" $(PYTEST_ARGS)

lint: setup
	@$(ENV) python -m flake8 hoigpt_ros test bench launch setup.py && python -m pydocstyle hoigpt_ros

bench: setup
	@$(ENV) for b in bench/bench_*.py; do echo "== $$b"; python $$b || exit 1; done

clean:
	rm -rf build install log
