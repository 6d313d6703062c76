# Quick start targets; each sets up .venv on first use.
.PHONY: quickstart test test-all bench env

env:
	@bash scripts/ensure_env.sh

quickstart: env
	.venv/bin/cashmarl quickstart

# Two workers (one per core), each test file on one worker so module-scoped fixtures compile once.
test: env
	.venv/bin/python -m pytest -m "not slow" -n 2 --dist loadfile

test-all: env
	.venv/bin/python -m pytest -n 2 --dist loadfile

bench: env
	.venv/bin/python benchmarks/env_throughput.py
