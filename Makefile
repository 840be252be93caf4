# hilbridge -- see README.md.  Every target sets up .venv itself on a fresh machine.
PYTHON ?= python3
VENV ?= .venv
PY := $(VENV)/bin/python
NATIVE_SOURCES := $(wildcard firmware/core/*.[ch] sim_device/avr/*.[ch] firmware/core/*.def firmware/hal/*.h firmware/hal/sim/*.[ch] sim_device/csrc/*.[ch] host/csrc/*.[ch] motor_models/csrc/*.[ch])
STAMP := $(VENV)/.hilbridge-installed
BENCH_STAMP := $(VENV)/.hilbridge-bench-installed
# The versions the suite last passed on (make lock refreshes it); pyproject.toml keeps ranges.
CONSTRAINTS := constraints.txt
PIP_INSTALL := $(PY) -m pip install -q -c $(CONSTRAINTS)
# Every extra a make target installs: make lock resolves and tests them together.
LOCK_EXTRAS := dev,bench
LOCK_VENV := build/lock-venv
# The tests whose results come out of linear algebra (tuning, IK, dynamics, plants): .ci/run runs
# them again under other OpenBLAS kernels (OPENBLAS_CORETYPE), where rounding differs.
NUMERIC_TESTS := $(sort $(wildcard tests/test_tun*.py tests/test_ik*.py tests/test_dynamics.py \
    tests/test_arm_dynamics.py tests/test_kinematics.py tests/test_plant.py tests/test_arm_plant.py \
    tests/test_motor_models.py tests/test_trajectory.py tests/test_cli_arm.py))

.PHONY: all install test test-numeric lock demo bench lint format clean firmware-avr firmware-size \
    avr-sim arduino-sketch fuzz fuzz-build

all: test

$(STAMP): pyproject.toml setup.py $(CONSTRAINTS) $(NATIVE_SOURCES)
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PIP_INSTALL) -e '.[dev]'
	touch $@

install: $(STAMP)

# the bench extra: roboticstoolbox-python, whose ik_LM bench_ik.py times beside host.arm.ik
$(BENCH_STAMP): $(STAMP)
	$(PIP_INSTALL) -e '.[dev,bench]'
	touch $@

# Two workers (pytest-xdist) on the two cores of the machines CI runs on; a file's tests stay on
# one worker (--dist loadfile), so its module fixtures (C builds, emulators) start once.
TEST_WORKERS ?= 2

test: $(STAMP)
	$(PY) -m pytest -q -n $(TEST_WORKERS) --dist loadfile

test-numeric: $(STAMP)
	$(PY) -m pytest -q $(NUMERIC_TESTS)

# Refresh constraints.txt: the newest releases pip resolves today for every extra, in a venv of
# their own, written only if the whole suite passes on them.
lock:
	rm -rf $(LOCK_VENV)
	$(PYTHON) -m venv $(LOCK_VENV)
	$(LOCK_VENV)/bin/python -m pip install -q --upgrade pip
	$(LOCK_VENV)/bin/python -m pip install -q -e '.[$(LOCK_EXTRAS)]'
	$(LOCK_VENV)/bin/python -m pytest -q
	{ echo "# The versions the suite passed on (make lock, $$(date -u +%F), Python $$($(LOCK_VENV)/bin/python -c 'import platform; print(platform.python_version())')): make installs these."; \
	  $(LOCK_VENV)/bin/python -m pip freeze --exclude-editable; } > $(CONSTRAINTS)
	rm -rf $(LOCK_VENV)
	@echo "constraints.txt refreshed; commit it"

demo: $(STAMP)
	$(VENV)/bin/hilbridge demo

bench: $(BENCH_STAMP)
	@if command -v avr-gcc >/dev/null 2>&1 && [ -e /usr/include/simavr/sim_avr.h ]; then \
	    $(MAKE) -s firmware-avr avr-sim; fi
	$(PY) benchmarks/run.py

lint: $(STAMP)
	$(VENV)/bin/ruff check host motor_models sim_device tests benchmarks

# The sketch for the Arduino Mega 2560 (3 axes) and the Uno (2 axes): firmware/arduino/avr.mk.
firmware-avr:
	$(MAKE) -f firmware/arduino/avr.mk BOARD=mega
	$(MAKE) -f firmware/arduino/avr.mk BOARD=uno
	$(MAKE) -f firmware/arduino/avr.mk BOARD=mega NAME=mega-1axis AVR_DEFS=-DHB_AXES=1
	$(MAKE) -f firmware/arduino/avr.mk BOARD=mega NAME=mega-noguard AVR_DEFS=-DHB_EDGE_GUARD_OFF

firmware-size: firmware-avr
	avr-size -C --mcu=atmega2560 build/avr/hilbridge-mega.elf
	avr-size -C --mcu=atmega328p build/avr/hilbridge-uno.elf

# The same firmware as a sketch folder for the Arduino IDE (File > Open build/arduino/hilbridge/
# hilbridge.ino; board Mega 2560: 3 axes, Uno: 2).  The IDE compiles the folder's sources with no
# project flags and copies only C/C++ files into its build: so every source starts with
# `#include "board_config.h"` (#line 1 keeps the diagnostics' line numbers), and the .def tables
# become _def.h headers.
SKETCH_DIR := build/arduino/hilbridge
SKETCH_SRC := firmware/arduino/hilbridge.ino \
              $(wildcard firmware/arduino/*.[ch] firmware/arduino/*.S firmware/core/*.[ch] firmware/core/*.def) \
              firmware/hal/hal.h
arduino-sketch: $(SKETCH_DIR)/hilbridge.ino
$(SKETCH_DIR)/hilbridge.ino: $(SKETCH_SRC)
	rm -rf $(SKETCH_DIR) && mkdir -p $(SKETCH_DIR)
	cp $(filter %.h %.S,$(SKETCH_SRC)) $(SKETCH_DIR)/
	for f in $(filter %.def,$(SKETCH_SRC)); do b=$${f##*/}; cp $$f $(SKETCH_DIR)/$${b%.def}_def.h; done
	for f in $(filter %.c,$(SKETCH_SRC)); do b=$${f##*/}; \
	    { echo '#include "board_config.h"'; echo "#line 1 \"$$b\""; cat $$f; } > $(SKETCH_DIR)/$$b; done
	sed -i 's/^#include "\(.*\)\.def"/#include "\1_def.h"/' $(SKETCH_DIR)/*.[ch]
	cp firmware/arduino/hilbridge.ino $@

# The avr tier's harness (sim_device/avr): simavr + the native plant, a library for ctypes.
AVR_SIM_LIB := build/avr/libhbavr.so
avr-sim: $(AVR_SIM_LIB)
# the same plant and arm sources as the native tier (sim_device/csrc, motor_models/csrc)
# one list of sources for this target and for setup.py's extension: sim_device/avr/build_config.py
AVR_SIM_SOURCES := $(shell $(PYTHON) sim_device/avr/build_config.py)
$(AVR_SIM_LIB): $(AVR_SIM_SOURCES) sim_device/avr/harness.h sim_device/csrc/plant.h \
    sim_device/csrc/arm.h sim_device/csrc/pty_io.h sim_device/csrc/faults.h \
    $(wildcard motor_models/csrc/*.h)
	@mkdir -p build/avr
	$(CC) -std=c99 -O2 -Wall -Wextra -Werror -fPIC -shared -Isim_device/csrc -Imotor_models/csrc \
	    $(AVR_SIM_SOURCES) -lsimavr -lelf -lm -o $@

# Fuzzing (docs/robustness.md): the libFuzzer harnesses of the Dynamixel slave and the CANopen nodes
# (fuzz/fuzz_*.c on the C unit tests' recording HAL) and the host's status parser under atheris,
# FUZZ_SECONDS each.  The corpora grow in build/fuzz/corpus/ (seeds: fuzz/corpus/, committed), the
# logs are build/fuzz/*.log (benchmarks/bench_fuzz.py reads them), a crash input lands in
# build/fuzz/crashes/ and fails the target: keep it in fuzz/regressions/<harness>/ with its fix.
FUZZ_SECONDS ?= 60
FUZZ_HARNESSES := dxl canopen
FUZZ_BUILD := build/fuzz
FUZZ_CC ?= clang
FUZZ_CFLAGS := -std=c99 -g -O1 -Wall -Wextra -Werror -fno-sanitize-recover=all \
    -fno-omit-frame-pointer -Ifirmware/core -Ifirmware/hal -Itests/c -Ifuzz
FUZZ_SOURCES := $(wildcard firmware/core/*.c) tests/c/hal_test.c tests/c/dxl_packet.c
FUZZ_DEPS := $(FUZZ_SOURCES) $(wildcard firmware/core/*.h firmware/core/*.def tests/c/*.h) \
    $(wildcard fuzz/*.h)
# atheris: libFuzzer for Python (the host's status parser); a wheel for CPython 3.11 on PyPI
FUZZ_STAMP := $(VENV)/.hilbridge-fuzz-installed
ATHERIS := atheris==3.0.0

$(FUZZ_BUILD)/fuzz_%: fuzz/fuzz_%.c $(FUZZ_DEPS)
	@mkdir -p $(FUZZ_BUILD)
	$(FUZZ_CC) $(FUZZ_CFLAGS) -fsanitize=fuzzer,address,undefined $< $(FUZZ_SOURCES) -lm -o $@

# (on the venv as it is: a firmware change rebuilds the harnesses, not the package)
$(FUZZ_STAMP):
	test -x $(PY) || $(MAKE) install
	$(PY) -m pip install -q $(ATHERIS)
	touch $@

fuzz-build: $(FUZZ_HARNESSES:%=$(FUZZ_BUILD)/fuzz_%) $(FUZZ_STAMP)

fuzz: fuzz-build
	@mkdir -p $(FUZZ_BUILD)/crashes
	@for h in $(FUZZ_HARNESSES); do \
	    mkdir -p $(FUZZ_BUILD)/corpus/$$h; \
	    echo "fuzz: $$h for $(FUZZ_SECONDS) s (log $(FUZZ_BUILD)/$$h.log)"; \
	    $(FUZZ_BUILD)/fuzz_$$h -max_total_time=$(FUZZ_SECONDS) -print_final_stats=1 \
	        -dict=fuzz/$$h.dict -artifact_prefix=$(FUZZ_BUILD)/crashes/$$h- \
	        $(FUZZ_BUILD)/corpus/$$h fuzz/corpus/$$h > $(FUZZ_BUILD)/$$h.log 2>&1 \
	        || { grep -m1 -B2 -A2 'invariant\|ERROR:\|runtime error' $(FUZZ_BUILD)/$$h.log; \
	             tail -12 $(FUZZ_BUILD)/$$h.log; exit 1; }; \
	    tail -1 $(FUZZ_BUILD)/$$h.log; \
	done
	@echo "fuzz: status_parser for $(FUZZ_SECONDS) s (log $(FUZZ_BUILD)/status_parser.log)"
	@mkdir -p $(FUZZ_BUILD)/corpus/status_parser
	@$(PY) fuzz/fuzz_status_parser.py -max_total_time=$(FUZZ_SECONDS) -print_final_stats=1 \
	    -artifact_prefix=$(FUZZ_BUILD)/crashes/status_parser- $(FUZZ_BUILD)/corpus/status_parser \
	    fuzz/corpus/status_parser > $(FUZZ_BUILD)/status_parser.log 2>&1 \
	    || { tail -40 $(FUZZ_BUILD)/status_parser.log; exit 1; }

clean:
	rm -rf build tests/c/build sim_device/*.so *.egg-info
