# Coverage-guided fuzzing of the firmware's link parser and message handlers (libFuzzer, clang,
# AddressSanitizer + UndefinedBehaviorSanitizer). Included by the top Makefile after
# firmware/firmware.mk (it uses LAW_GEN, MAVGEN_STAMP, FW_SRC_DIR, GEN, PY). Targets:
#   make fuzz [FUZZ_SECONDS=600]   run; writes $(FUZZ_REPORT).json / .md (executions, coverage,
#                                  crashes); exits non-zero when a crash was found. Then (unless
#                                  FUZZ_COVERAGE=0) line / branch coverage of firmware/src/core
#                                  by the corpus, from a clang source-coverage build
#   make fuzz-build                build/fuzz/fuzz_link only
#   make fuzz-seeds                regenerate the committed seed corpus firmware/fuzz/corpus/
#   make fuzz-deps                 clang-14 + libclang-rt-14-dev (apt-get, when missing; root)
# Crashing inputs land in build/fuzz/artifacts/; replay one with: build/fuzz/fuzz_link FILE

FUZZ_SECONDS ?= 600
FUZZ_CC ?= clang-14
FUZZ_DEB_PACKAGES := clang-14 libclang-rt-14-dev
FUZZ_DIR := $(BUILD)/fuzz
FUZZ_BIN := $(FUZZ_DIR)/fuzz_link
FUZZ_SEEDS := firmware/fuzz/corpus
FUZZ_CORPUS ?= $(FUZZ_DIR)/corpus
FUZZ_ARTIFACTS ?= $(FUZZ_DIR)/artifacts
FUZZ_REPORT ?= $(BUILD)/robustness/fuzz
FUZZ_JOBS ?= 1
FUZZ_COVERAGE ?= 1
FUZZ_COV_BIN := $(FUZZ_DIR)/fuzz_link_cov
LLVM_PROFDATA ?= llvm-profdata-14
LLVM_COV ?= llvm-cov-14
# the target: fuzz_link.c (entry, main loop) and its units (fuzz_link.h)
FUZZ_SRC := $(wildcard $(FW_SRC_DIR)/core/*.c) $(GEN)/scout_law.c tests/firmware/host_hal.c \
  $(wildcard firmware/fuzz/*.c)
FUZZ_HDR := $(wildcard $(FW_SRC_DIR)/core/*.h) $(wildcard firmware/fuzz/*.h)
FUZZ_CFLAGS := -std=gnu11 -g -O1 -fno-omit-frame-pointer \
  -fsanitize=fuzzer,address,undefined -fno-sanitize-recover=undefined \
  -Wall -Wextra -Werror -Wshadow -Wno-unused-function \
  -I$(FW_SRC_DIR) -I$(GEN) -isystem $(MAVGEN_DIR)

.PHONY: fuzz fuzz-build fuzz-seeds fuzz-deps

fuzz-deps: $(BUILD)/.fuzz-deps-ok
$(BUILD)/.fuzz-deps-ok:
	@missing=""; for p in $(FUZZ_DEB_PACKAGES); do dpkg -s $$p >/dev/null 2>&1 || missing="$$missing $$p"; done; \
	if [ -n "$$missing" ]; then \
	  echo "installing Debian packages:$$missing"; \
	  if [ "$$(id -u)" != 0 ]; then echo "error: need root to apt-get install$$missing" >&2; exit 1; fi; \
	  apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq $$missing >/dev/null; \
	fi
	@mkdir -p $(BUILD) && touch $@

fuzz-build: $(FUZZ_BIN)
$(FUZZ_BIN): $(FUZZ_SRC) $(FUZZ_HDR) firmware/fuzz/fuzz.mk \
    | $(LAW_GEN) $(MAVGEN_STAMP) $(BUILD)/.fuzz-deps-ok
	@mkdir -p $(@D)
	$(FUZZ_CC) $(FUZZ_CFLAGS) $(FUZZ_SRC) -o $@ -lm

# Source coverage of the corpus: the same target without sanitizers, clang coverage mapping.
$(FUZZ_COV_BIN): $(FUZZ_SRC) $(FUZZ_HDR) firmware/fuzz/fuzz.mk \
    | $(LAW_GEN) $(MAVGEN_STAMP) $(BUILD)/.fuzz-deps-ok
	@mkdir -p $(@D)
	$(FUZZ_CC) -std=gnu11 -g -O1 -fsanitize=fuzzer -fprofile-instr-generate -fcoverage-mapping \
	  -I$(FW_SRC_DIR) -I$(GEN) -isystem $(MAVGEN_DIR) $(FUZZ_SRC) -o $@ -lm

fuzz: $(FUZZ_BIN) $(if $(filter 1,$(FUZZ_COVERAGE)),$(FUZZ_COV_BIN))
	@mkdir -p $(FUZZ_CORPUS) $(FUZZ_ARTIFACTS) $(dir $(FUZZ_REPORT))
	$(PY) firmware/fuzz/run_fuzz.py --bin $(FUZZ_BIN) --seconds $(FUZZ_SECONDS) \
	  --seeds $(FUZZ_SEEDS) --corpus $(FUZZ_CORPUS) --artifacts $(FUZZ_ARTIFACTS) \
	  --jobs $(FUZZ_JOBS) --report $(FUZZ_REPORT) \
	  $(if $(filter 1,$(FUZZ_COVERAGE)),--coverage-bin $(FUZZ_COV_BIN) \
	    --llvm-profdata $(LLVM_PROFDATA) --llvm-cov $(LLVM_COV) --source-dir $(FW_SRC_DIR)/core)

# Seeds: valid frames packed by pymavlink with the generated dialect module (deterministic:
# fixed timestamps, key and sequence numbers); committed, and checked against a fresh run by
# tests/robustness/test_fuzz.py.
fuzz-seeds: $(MAVGEN_STAMP)
	$(PY) firmware/fuzz/make_seeds.py --module $(MAVGEN_DIR)/python/scout_mavlink.py \
	  --out $(FUZZ_SEEDS)
