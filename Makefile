# Quick start targets; each sets up .venv on first use.
.PHONY: quickstart test test-all bench env

env:
	@bash scripts/ensure_env.sh

quickstart: env
	.venv/bin/cashmarl quickstart

test: env
	.venv/bin/python -m pytest -m "not slow"

test-all: env
	.venv/bin/python -m pytest

bench: env
	.venv/bin/python benchmarks/env_throughput.py
