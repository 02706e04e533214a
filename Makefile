# Two commands do everything on a fresh machine: `make demo` and `make test`.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
CC ?= gcc
# The firmware gate: strict C99, no warnings, no silent double promotion.
CFLAGS ?= -O2
STRICT := -std=c99 -pedantic -Wall -Wextra -Werror -Wshadow -Wvla -Wdouble-promotion -Wfloat-conversion

CONFIGS := $(wildcard configs/*.toml)
NAMES := $(patsubst generated/%.json,%,$(wildcard generated/*.json))
LIBS := $(patsubst %,build/lib%.so,$(NAMES))

.PHONY: all venv generate build demo test test-slow clean

all: build

$(VENV)/.installed: pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[test]'
	touch $@

venv: $(VENV)/.installed

# Regenerate the committed C from the shipped configs (deterministic).
generate: $(VENV)/.installed
	$(PY) -m codegen --out generated $(CONFIGS)

build: $(LIBS)

build/%.o: generated/%.c generated/*.h
	@mkdir -p build
	$(CC) $(STRICT) $(CFLAGS) -fPIC -Igenerated -c $< -o $@

build/lib%.so: build/%.o build/%_api.o
	$(CC) -shared -o $@ $^ -lm

demo: $(VENV)/.installed
	$(MAKE) build
	$(PY) -m runtime simulate configs/paper_fig4.toml --out out/paper_fig4
	@echo "figure: out/paper_fig4/figure.png"

test: $(VENV)/.installed
	$(MAKE) build
	$(PY) -m pytest -m "not slow" -q

test-slow: $(VENV)/.installed
	$(MAKE) build
	$(PY) -m pytest -m slow -q

clean:
	rm -rf build out
