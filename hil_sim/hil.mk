# The simulator bridge (hil_sim/bridge): libsimavr + the plant protocol of hil_sim/PROTOCOL.md.
# Included by the top Makefile; also usable alone: make -f hil_sim/hil.mk hil-bridge BUILD=build
BUILD ?= build
HIL_BRIDGE := $(BUILD)/hil/scout-bridge
HIL_BRIDGE_SRC := $(wildcard hil_sim/bridge/*.c)
HIL_BRIDGE_HDR := $(wildcard hil_sim/bridge/*.h) hil_sim/scout_hil/plant.h
# Recursive (=): pkg-config runs when the recipe does, after `deps` has installed it.
HIL_CFLAGS = -O2 -std=gnu11 -Wall -Wextra -Werror $(shell pkg-config --cflags simavr)
HIL_LIBS = $(shell pkg-config --libs simavr) -lutil -ldl

# From the top Makefile the Debian packages (libsimavr-dev, gcc-avr, ...) are checked first.
HIL_DEPS := $(if $(DEB_PACKAGES),$(BUILD)/.deps-ok)

.PHONY: hil-bridge
hil-bridge: $(HIL_BRIDGE)

$(HIL_BRIDGE): $(HIL_BRIDGE_SRC) $(HIL_BRIDGE_HDR) hil_sim/hil.mk | $(HIL_DEPS)
	@mkdir -p $(dir $@)
	$(CC) $(HIL_CFLAGS) -o $@ $(HIL_BRIDGE_SRC) $(HIL_LIBS)
