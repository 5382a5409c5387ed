# Firmware for the Arduino Mega 2560: generated headers, AVR build, size budget, flashing.
# Included by the top Makefile (which defines PY, VENV, BUILD, ROBOT). Targets:
#   make firmware [LAW=psa1g40q] build/firmware/scout.elf + scout.hex, prints flash / RAM use
#   make firmware-gen           only the generated headers (build/gen/, build/gen/mavlink/)
#   make flash PORT=/dev/ttyACM0  (scout-host flash: checks, then avrdude through the bootloader)
#   make firmware-sim-harness   build/firmware/sim_harness (simavr smoke-test runner)

# Default law: the fixed-point grid PSA (Q15, 9 x 9 nodes over q2, q3): about 3 600 cycles per
# arm, within 0.31 % of the exact SDRE on the accuracy set, so a whole update takes ~16 400
# cycles at worst (interrupts included) and CTRL_PERIOD_MS can be 5 (200 Hz). LAW=psa1 is the study's float law (the naive
# emission, ~180 000 cycles per arm: 50 ms only).
LAW ?= psa1g40q
PORT ?=
GEN := $(BUILD)/gen
MAVGEN_DIR := $(GEN)/mavlink
FW_OUT := $(BUILD)/firmware
FW_SRC_DIR := firmware/src
FW_DIALECT := firmware/dialect/scout.xml

MCU := atmega2560
F_CPU := 16000000UL
AVR_CC := avr-gcc
AVR_OBJCOPY := avr-objcopy
AVR_SIZE := avr-size
AVRDUDE := avrdude
FW_RAM_BUDGET := 4096  # static RAM (.data + .bss + .noinit) limit: 50 % of 8 KiB

# Build the venv only when there is none (an existing one is used as it is).
FW_PYDEP := $(if $(wildcard $(PY)),,$(VENV)/.installed)

FW_SRC := $(FW_SRC_DIR)/main.c $(wildcard $(FW_SRC_DIR)/avr/*.c) $(wildcard $(FW_SRC_DIR)/core/*.c)
FW_OBJ := $(patsubst $(FW_SRC_DIR)/%.c,$(FW_OUT)/obj/%.o,$(FW_SRC)) $(FW_OUT)/obj/gen/scout_law.o
FW_ELF := $(FW_OUT)/scout.elf
FW_HEX := $(FW_OUT)/scout.hex

FW_WARN := -Wall -Wextra -Werror -Wshadow -Wstrict-prototypes -Wmissing-prototypes -Wundef
FW_CFLAGS := -mmcu=$(MCU) -DF_CPU=$(F_CPU) -Os -g -std=gnu11 $(FW_WARN) \
  -ffunction-sections -fdata-sections -fno-common \
  '-DCORE_FLASH=__attribute__((__progmem__))' \
  -I$(FW_SRC_DIR) -I$(GEN) -isystem $(MAVGEN_DIR) -MMD -MP
# .bootpad: avr/watchdog.c's landing pad for the stock bootloader's jump after a watchdog reset
# (it calls byte 0x20000, see core/reset.c); -u keeps it although nothing references it.
FW_LDFLAGS := -mmcu=$(MCU) -Wl,--gc-sections -Wl,-Map=$(FW_OUT)/scout.map \
  -Wl,--section-start=.bootpad=0x20000 -Wl,-u,boot_pad

LAW_GEN := $(GEN)/scout_law.h $(GEN)/scout_law.c $(GEN)/scout_contract.h
MAVGEN_STAMP := $(MAVGEN_DIR)/.stamp
CODEGEN_DEPS := $(wildcard codegen/scout_model/*.py codegen/scout_codegen/*.py codegen/scout_codegen/templates/*) \
  $(wildcard codegen/robots/$(ROBOT).toml) $(FW_DIALECT) firmware/dialect/contract.toml

.PHONY: firmware firmware-gen flash fw-port-given fw-size fw-always firmware-sim-harness

firmware: $(FW_HEX) fw-size

firmware-gen: $(LAW_GEN) $(MAVGEN_STAMP)

# --- generated control law and robot constants (scout_codegen) ---
# law.cfg changes only when ROBOT or LAW does, so switching either regenerates.
$(GEN)/law.cfg: fw-always
	@mkdir -p $(@D)
	@echo '$(ROBOT) $(LAW)' | cmp -s - $@ || echo '$(ROBOT) $(LAW)' > $@

$(LAW_GEN) &: $(GEN)/law.cfg $(CODEGEN_DEPS) | $(FW_PYDEP)
	PYTHONPATH=codegen$${PYTHONPATH:+:$$PYTHONPATH} $(PY) -m scout_codegen.cli emit-c --robot $(ROBOT) --law $(LAW) --out $(GEN)
	@touch $(LAW_GEN)

# --- MAVLink: C headers for the firmware, Python module for the host ---
# mavgen resolves <include> next to the dialect, so the pinned pymavlink's common / standard /
# minimal XML are copied beside it; the build date mavgen writes is pinned so that the output is
# byte-identical from run to run.
$(MAVGEN_STAMP): $(FW_DIALECT) firmware/firmware.mk | $(FW_PYDEP)
	@rm -rf $(MAVGEN_DIR)
	@mkdir -p $(MAVGEN_DIR)/xml $(MAVGEN_DIR)/python
	@d=$$($(PY) -c 'import os, pymavlink; print(os.path.join(os.path.dirname(pymavlink.__file__), "dialects", "v20"))') && \
	  cp $$d/common.xml $$d/standard.xml $$d/minimal.xml $(MAVGEN_DIR)/xml/
	@cp $(FW_DIALECT) $(MAVGEN_DIR)/xml/scout.xml
	$(PY) -m pymavlink.tools.mavgen --lang=C --wire-protocol=2.0 --output=$(MAVGEN_DIR) \
	  $(MAVGEN_DIR)/xml/scout.xml > $(MAVGEN_DIR)/mavgen-c.log || { cat $(MAVGEN_DIR)/mavgen-c.log; exit 1; }
	@sed -i 's/^#define MAVLINK_BUILD_DATE .*/#define MAVLINK_BUILD_DATE "pinned"/' \
	  $(MAVGEN_DIR)/*/version.h
	$(PY) -m pymavlink.tools.mavgen --lang=Python3 --wire-protocol=2.0 \
	  --output=$(MAVGEN_DIR)/python/scout_mavlink.py $(MAVGEN_DIR)/xml/scout.xml \
	  > $(MAVGEN_DIR)/mavgen-py.log || { cat $(MAVGEN_DIR)/mavgen-py.log; exit 1; }
	@touch $@

# --- AVR build ---
$(FW_OUT)/obj/%.o: $(FW_SRC_DIR)/%.c | $(LAW_GEN) $(MAVGEN_STAMP)
	@mkdir -p $(@D)
	$(AVR_CC) $(FW_CFLAGS) -c $< -o $@

$(FW_OUT)/obj/gen/scout_law.o: $(GEN)/scout_law.c | $(MAVGEN_STAMP)
	@mkdir -p $(@D)
	$(AVR_CC) $(FW_CFLAGS) -c $< -o $@

$(FW_ELF): $(FW_OBJ)
	$(AVR_CC) $(FW_LDFLAGS) $(FW_OBJ) -o $@ -lm

$(FW_HEX): $(FW_ELF)
	$(AVR_OBJCOPY) -O ihex -R .eeprom -R .fuse -R .lock -R .signature $< $@

# Flash and static RAM use; fails when static RAM exceeds the budget.
fw-size: $(FW_ELF)
	@$(AVR_SIZE) --format=avr --mcu=$(MCU) $<
	@$(AVR_SIZE) -A $< | awk -v budget=$(FW_RAM_BUDGET) -v law='$(LAW)' \
	  '$$1==".text"||$$1==".data"||$$1==".bootpad"{flash+=$$2} $$1==".data"||$$1==".bss"||$$1==".noinit"{ram+=$$2} \
	   END{printf "firmware (law %s): flash %d B (%.1f %% of 256 KiB), static RAM %d B (%.1f %% of 8 KiB, budget %d B)\n", \
	       law, flash, 100*flash/262144, ram, 100*ram/8192, budget; \
	       if (ram > budget) {print "error: static RAM over budget" > "/dev/stderr"; exit 1}}'

-include $(FW_OBJ:.o=.d)

# --- flashing through the stock bootloader (stk500v2, "wiring") ---
# scout-host flash is the one flashing path: it checks the hex (Intel hex, built for the
# ATmega2560, within the application section) and the port (present, a serial device, not in
# use) before avrdude runs, and bounds avrdude's run (7.1 can hang on a missing port).
flash: fw-port-given firmware
	$(PY) -m scout_host flash --port $(PORT) --hex $(FW_HEX)

fw-port-given:
	@if [ -z "$(PORT)" ]; then \
	  echo "error: no serial port given; use: make flash PORT=/dev/ttyACM0" >&2; exit 2; fi

# --- simavr smoke-test runner (test-only; the full closed-loop bridge lives in hil_sim/) ---
firmware-sim-harness: $(FW_OUT)/sim_harness
$(FW_OUT)/sim_harness: tests/firmware/sim_harness.c
	@mkdir -p $(@D)
	gcc -O2 -Wall -Wextra -Werror $< -o $@ $$(pkg-config --cflags --libs simavr) -lelf -lutil
