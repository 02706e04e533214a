# Two commands do everything on a fresh machine: `make demo` and `make test`.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
CC ?= gcc
# The firmware gate: strict C99, no warnings, no silent double promotion.
CFLAGS ?= -O3
# The flags live in one file, which runtime/build.py reads too (an installed copy has no Makefile).
STRICT := $(shell cat codegen/templates/cflags.txt)

# The shipped configs whose C is committed: all but the URDF arms', whose megabytes of C
# (30 s to compile) are generated and built on first use instead (tests/mutants.py skips them too).
CONFIGS := $(shell grep -L '^robot = "urdf"' configs/*.toml)
# Where `build` reads C and writes libraries; the runtime points these at its
# cache to build a structure that has no committed code (runtime/library.py).
GEN ?= generated
BUILD ?= build
NAMES := $(patsubst $(GEN)/%.json,%,$(wildcard $(GEN)/*.json))
LIBS := $(patsubst %,$(BUILD)/lib%.so,$(NAMES)) $(patsubst %,$(BUILD)/lib%_float.so,$(NAMES))

FW := examples/firmware
FW_SCENARIO := $(FW)/paper_fig4_scenario.h
FW_REF := $(FW)/reference.h
PAPER := fjr_paper_two_link_s2_c2
PAPER_SRC := generated/$(PAPER).c generated/$(PAPER)_api.c
FW_SRC := $(FW)/main.c $(PAPER_SRC)
# Cortex-M4F: single-precision hardware float, so the float build must call no double code.
ARM_M4 := -mcpu=cortex-m4 -mthumb -mfpu=fpv4-sp-d16 -mfloat-abi=hard
ARM_EABI_CC ?= arm-none-eabi-gcc
ARM_LINUX_CC ?= arm-linux-gnueabihf-gcc

.PHONY: all venv generate build demo test test-slow docs docs-figures clean firmware firmware-arm firmware-arm-law precision harness bench identification-study realtime-c realtime mutants tolerances tune tune-frontier

all: build

$(VENV)/.installed: pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[test,mujoco]'
	touch $@

venv: $(VENV)/.installed

# Regenerate the committed C from the shipped configs (deterministic), then the
# firmware example's scenario header, which needs the built library.
generate: $(VENV)/.installed
	$(PY) -m codegen --out generated $(CONFIGS)
	$(MAKE) build
	$(PY) -m runtime export-scenario configs/paper_fig4.toml --out $(FW_SCENARIO)

build: $(LIBS)

# Calls between the library's own functions bind inside it (no PLT interposition): runtime/build.py's PIC, SHARED.
PIC := -fPIC -fno-semantic-interposition
SHARED := -shared -Wl,-Bsymbolic

# What the runtime checks against generated/ before loading, from its one definition (runtime/build.py).
digest = $(shell $(PYTHON) runtime/build.py digest $(1) $(GEN))

$(BUILD)/%.o: $(GEN)/%.c $(GEN)/*.h
	@mkdir -p $(BUILD)
	$(CC) $(STRICT) $(CFLAGS) $(PIC) -I$(GEN) -c $< -o $@

$(BUILD)/%_api.o: $(GEN)/%_api.c $(GEN)/*.h
	@mkdir -p $(BUILD)
	$(CC) $(STRICT) $(CFLAGS) $(PIC) -I$(GEN) -DFJR_SOURCE_DIGEST='"$(call digest,$*)"' -c $< -o $@

$(BUILD)/lib%.so: $(BUILD)/%.o $(BUILD)/%_api.o
	$(CC) $(SHARED) -o $@ $^ -lm

$(BUILD)/float/%.o: $(GEN)/%.c $(GEN)/*.h
	@mkdir -p $(BUILD)/float
	$(CC) $(STRICT) $(CFLAGS) -DFJR_FLOAT $(PIC) -I$(GEN) -c $< -o $@

$(BUILD)/float/%_api.o: $(GEN)/%_api.c $(GEN)/*.h
	@mkdir -p $(BUILD)/float
	$(CC) $(STRICT) $(CFLAGS) -DFJR_FLOAT $(PIC) -I$(GEN) -DFJR_SOURCE_DIGEST='"$(call digest,$*)"' -c $< -o $@

$(BUILD)/lib%_float.so: $(BUILD)/float/%.o $(BUILD)/float/%_api.o
	$(CC) $(SHARED) -o $@ $^ -lm

demo: $(VENV)/.installed
	$(MAKE) build
	$(PY) -m runtime simulate configs/paper_fig4.toml --out out/paper_fig4
	@echo "figure: out/paper_fig4/figure.png"

test: $(VENV)/.installed
	$(MAKE) build
	$(PY) -m pytest -m "not slow" -q -n auto

# The documentation site, from docs/ into site/: every warning (a broken link or anchor, a page
# not in the navigation, a docstring mkdocstrings cannot read) is an error.
$(VENV)/.docs: pyproject.toml $(VENV)/.installed
	$(PY) -m pip install --quiet -e '.[docs]'
	touch $@

docs: $(VENV)/.docs
	NO_MKDOCS_2_WARNING=1 $(VENV)/bin/mkdocs build --strict --quiet

# The figures the tutorial shows, drawn again from the shipped configs.
docs-figures: $(VENV)/.installed
	$(MAKE) build
	$(PY) -m runtime simulate configs/paper_fig4.toml --out out/docs/paper_fig4
	cp out/docs/paper_fig4/figure.png docs/paper_fig4.png
	$(PY) -m runtime compare configs/paper_fig4.toml configs/paper_fig4_hardware.toml --out docs/hardware.png
	$(PY) -m runtime simulate configs/ur5_table_hardware.toml --out out/docs/ur5_table
	cp out/docs/ur5_table/figure.png docs/ur5_table.png
	$(PY) -m runtime simulate configs/paper_fig4_contact.toml --out out/docs/contact
	cp out/docs/contact/figure.png docs/contact.png
	$(PY) -m runtime compare-plants configs/three_link_wall.toml --out out/docs/compare_plants
	cp out/docs/compare_plants/compare-plants.png docs/compare_plants.png

# The mutation gate: every curated bug of tests/mutants.py must make its tests fail.
mutants: $(VENV)/.installed
	$(PY) tests/mutants.py

# How far each assert_allclose sits above what it achieves (tests/tolerances.py).
tolerances: $(VENV)/.installed
	PYTHONPATH=tests $(PY) -m pytest -q -m "not slow" -p tolerances -p no:cacheprovider

test-slow: $(VENV)/.installed
	$(MAKE) build
	$(PY) -m pytest -m slow -q

# The C-only example on the host, in double and in float.
firmware: build/firmware/paper_fig4 build/firmware/paper_fig4_float

build/firmware/paper_fig4: $(FW_SRC) generated/*.h $(FW_SCENARIO) $(FW_REF)
	@mkdir -p build/firmware
	$(CC) $(STRICT) $(CFLAGS) -Igenerated -I$(FW) $(FW_SRC) -o $@ -lm

# The wall-clock loop in C only (Linux), and beside it the Python loop, on the paper scenario.
RT_RATE ?= 10000
RT_DURATION ?= 10
RT_SPIN ?= 90
build/realtime/loop: examples/realtime/loop.c $(PAPER_SRC) generated/*.h $(FW_SCENARIO) $(FW_REF)
	@mkdir -p build/realtime
	$(CC) $(STRICT) $(CFLAGS) -Igenerated -I$(FW) examples/realtime/loop.c $(PAPER_SRC) -o $@ -lm

realtime-c: build/realtime/loop
	@mkdir -p out/realtime
	build/realtime/loop $(RT_RATE) $(RT_DURATION) $(RT_SPIN) > out/realtime/realtime_c.json
	@echo "wrote out/realtime/realtime_c.json"

realtime: $(VENV)/.installed realtime-c
	$(PY) -m runtime realtime configs/paper_fig4.toml --rate $(RT_RATE) --duration $(RT_DURATION) --spin $(RT_SPIN) \
		--out out/realtime --compare out/realtime/realtime_c.json

# Gain design: from paper_fig4's gains to ones that meet the hardware targets, then the
# best the tuner finds at each torque limit, started from that result.
TUNE_START := examples/tune/paper_fig4_hardware_paper_gains.toml
tune: $(VENV)/.installed
	$(MAKE) build
	$(PY) -m runtime tune $(TUNE_START) --draws 8 --budget 400 --verify 200 --out out/tune
tune-frontier: $(VENV)/.installed
	$(PY) -m runtime tune out/tune/tuned.toml --draws 8 --budget 200 --verify 100 \
		--frontier tau_max=10,15,20,30 --out out/tune_frontier

# The float controller against the double one on the paper trajectory (figure and figures).
precision: $(VENV)/.installed
	$(MAKE) build
	$(PY) -m runtime precision configs/paper_fig4.toml --out out/precision

build/firmware/paper_fig4_float: $(FW_SRC) generated/*.h $(FW_SCENARIO) $(FW_REF)
	@mkdir -p build/firmware
	$(CC) $(STRICT) $(CFLAGS) -DFJR_FLOAT -Igenerated -I$(FW) $(FW_SRC) -o $@ -lm

# Cross builds: the controller for Cortex-M4F (size and stack report), and the
# example for ARM Linux, to run under qemu-arm.
firmware-arm: build/arm/m4f.txt build/arm/paper_fig4 build/arm/paper_fig4_float firmware-arm-law

# The UR5 law on Cortex-M4F and M7, float and double: size, stack, executed instructions under
# qemu-arm and the cycles they cost (bench/cycles.py); rerun every time, since the arm's C is
# generated into the cache from the current sources.
firmware-arm-law: $(VENV)/.installed
	$(MAKE) build
	$(PY) -m bench.cycles configs/ur5_table.toml --out build/arm/ur5_law

build/arm/m4f.txt: $(PAPER_SRC) generated/*.h
	@mkdir -p build/arm/m4f
	cd build/arm/m4f && $(ARM_EABI_CC) $(ARM_M4) $(STRICT) -O2 -DFJR_FLOAT -ffunction-sections \
	  -fdata-sections -fstack-usage -I../../../generated -c $(addprefix ../../../,$(PAPER_SRC))
	{ echo "# arm-none-eabi-size (Cortex-M4F, float)"; $(ARM_EABI_CC:gcc=size) build/arm/m4f/*.o; \
	  echo "# stack per function, bytes (gcc -fstack-usage; functions using none omitted)"; \
	  cat build/arm/m4f/*.su | awk -F'\t' '$$2 > 0 {n = split($$1, a, ":"); print a[n] "\t" $$2}' | sort -k2 -n -r; \
	  echo "# undefined symbols"; $(ARM_EABI_CC:gcc=nm) -u --format=just-symbols build/arm/m4f/*.o | sort -u; } > $@
	@cat $@

build/arm/paper_fig4: $(FW_SRC) generated/*.h $(FW_SCENARIO) $(FW_REF)
	@mkdir -p build/arm
	$(ARM_LINUX_CC) $(STRICT) -O2 -static -Igenerated -I$(FW) $(FW_SRC) -o $@ -lm

build/arm/paper_fig4_float: $(FW_SRC) generated/*.h $(FW_SCENARIO) $(FW_REF)
	@mkdir -p build/arm
	$(ARM_LINUX_CC) $(STRICT) -O2 -static -DFJR_FLOAT -Igenerated -I$(FW) $(FW_SRC) -o $@ -lm

# Benchmarks: not part of `make test` (see bench/run.py and docs/explanation/performance.md).
bench: $(VENV)/.installed
	$(MAKE) build
	$(PY) -m bench.run

# Identification on simulated robots 30 % off: accuracy, the hardware targets on the identified
# models, and the boxes' coverage (bench/identification.py, docs/how-to/identify.md; about an hour).
identification-study: $(VENV)/.installed
	$(MAKE) build
	$(PY) -m bench.identification --out build/identification

# One generated function of any built library, timed per call (bench/run.py's arm rows).
build/bench/function_timing: bench/c/function_timing.c bench/c/clock.h
	@mkdir -p build/bench
	$(CC) $(STRICT) $(CFLAGS) bench/c/function_timing.c -o $@ -ldl

build/bench/timing: bench/c/timing.c bench/c/clock.h $(PAPER_SRC) generated/*.h $(FW_SCENARIO) $(FW_REF)
	@mkdir -p build/bench
	$(CC) $(STRICT) $(CFLAGS) -Igenerated -I$(FW) bench/c/timing.c $(PAPER_SRC) -o $@ -lm

# Memory-safety harness (tests/test_harness.py runs it under valgrind and sanitizers).
HARNESS_SRC := tests/c/harness.c $(PAPER_SRC)
harness: build/harness/harness build/harness/harness_asan build/harness/eval_failed

build/harness/harness: $(HARNESS_SRC) generated/*.h $(FW_SCENARIO) $(FW_REF)
	@mkdir -p build/harness
	$(CC) $(STRICT) -O1 -g -Igenerated -I$(FW) $(HARNESS_SRC) -o $@ -lm

build/harness/harness_asan: $(HARNESS_SRC) generated/*.h $(FW_SCENARIO) $(FW_REF)
	@mkdir -p build/harness
	$(CC) $(STRICT) -O1 -g -fsanitize=address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer \
	  -Igenerated -I$(FW) $(HARNESS_SRC) -o $@ -lm

# EVAL_FAILED from the C: the generated functions wrapped at link time to fail on request.
WRAPPED := $(foreach f,controller controller_steady plant_rk4 plant_output sample sample_steady,-Wl,--wrap=$(PAPER)_$(f))
build/harness/eval_failed: tests/c/eval_failed.c $(PAPER_SRC) generated/*.h $(FW_SCENARIO) $(FW_REF)
	@mkdir -p build/harness
	$(CC) $(STRICT) -O1 -g -Igenerated -I$(FW) tests/c/eval_failed.c $(PAPER_SRC) $(WRAPPED) -o $@ -lm

clean:
	rm -rf build out site
