# Cooperative aerial manipulation: model -> generated C -> compiled library -> runtime.
PYTHON ?= python3
VENV   ?= .venv
PY     := $(VENV)/bin/python
CC     ?= gcc
# -O1: measured nearly all of -O3's speed at a third of the compile time (docs/design.md).
CFLAGS ?= -std=c99 -O1 -fPIC -Wall -Wextra -Werror
BUILD  := generated/build
SOURCES = $(sort $(wildcard generated/*.c))
OBJECTS = $(patsubst generated/%.c,$(BUILD)/%.o,$(SOURCES))

.PHONY: help venv codegen lib check-cc test run bench lint clean

help:
	@echo "make venv     create $(VENV) and install the project with its test tools"
	@echo "make codegen  regenerate generated/*.c + manifest.json and compile generated/libacm.so"
	@echo "make test     run the test suite (after codegen)"
	@echo "make run      the paper scenario end to end; figures in out/paper/"
	@echo "make bench    speed benchmark"
	@echo "make lint     ruff check + format check"

$(VENV)/.installed: pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e ".[dev]"
	@touch $@

venv: $(VENV)/.installed

codegen: $(VENV)/.installed
	$(PY) -m codegen
	@$(MAKE) --no-print-directory -j2 lib

lib: check-cc generated/libacm.so

check-cc:
	@command -v $(CC) >/dev/null 2>&1 || { echo "error: C compiler '$(CC)' not found: install gcc (e.g. apt-get install gcc) or set CC=" >&2; exit 2; }

$(BUILD)/%.o: generated/%.c
	@mkdir -p $(BUILD)
	$(CC) $(CFLAGS) -c $< -o $@

generated/libacm.so: $(OBJECTS)
	$(CC) -shared -o $@ $(OBJECTS) -lm
	@echo "compiled $@ from $(words $(OBJECTS)) C files"

test: codegen
	$(PY) -m pytest -q

run: codegen
	$(PY) -m runtime.simulate

bench: codegen
	$(PY) -m runtime.benchmark

lint: $(VENV)/.installed
	$(PY) -m ruff check .
	$(PY) -m ruff format --check .

clean:
	rm -rf $(BUILD) generated/libacm.so out
