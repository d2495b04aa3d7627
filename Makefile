# Two entry points for a fresh machine: `make demo` and `make test`. Both install first if needed.
PYTHON ?= $(shell pyenv which python3.12 2>/dev/null || command -v python3.12 || echo python3.12)
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: install demo test lint bench clean

install: $(STAMP)

# Reinstall only when the package metadata changes; torch goes in the same pip call as lerobot so
# that lerobot does not downgrade numpy.
$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip
	$(BIN)/python -m pip install -q torch==2.11.0 torchvision==0.26.0 -e '.[dev]'
	touch $(STAMP)

demo: install
	SDL_VIDEODRIVER=dummy $(BIN)/cogail demo

test: install
	SDL_VIDEODRIVER=dummy $(BIN)/python -m pytest -q

lint: install
	$(BIN)/ruff check . && $(BIN)/ruff format --check .

bench: install
	$(BIN)/python benchmarks/fetch_env.py
	$(BIN)/python benchmarks/dataset_build.py
	$(BIN)/python benchmarks/train_fetch.py
	$(BIN)/python benchmarks/minibatch_steps.py

clean:
	rm -rf $(VENV) outputs
