# Firmware builds from one set of core sources (lib/mecanav_core/src):
#   make test   host unit tests (g++)           -> build/host/fw_tests, run
#   make cross  Cortex-M3 objects + static lib  -> build/arm/libmecanav_core.a
#   make lib    host shared library (C API)     -> build/libmecanav_fw.so
# Debian packages: g++ make (host); gcc-arm-none-eabi libnewlib-arm-none-eabi
# libstdc++-arm-none-eabi-newlib (cross). The Due image itself: `pio run` (platformio.ini).

CORE_DIR := lib/mecanav_core/src
CORE_SRC := $(wildcard $(CORE_DIR)/*.cpp)
CORE_HDR := $(wildcard $(CORE_DIR)/*.h)
TEST_SRC := $(wildcard tests/*.cpp)
TEST_HDR := $(wildcard tests/*.h)
BUILD := build

CXX ?= g++
WARN := -Wall -Wextra -Werror -Wshadow
HOST_FLAGS := -std=c++17 -O2 $(WARN) -I$(CORE_DIR)

ARM_CXX := arm-none-eabi-g++
ARM_AR := arm-none-eabi-ar
ARM_FLAGS := -std=c++17 -Os -mcpu=cortex-m3 -mthumb -ffunction-sections -fdata-sections \
             -fno-exceptions -fno-rtti $(WARN) -I$(CORE_DIR)
ARM_OBJ := $(patsubst $(CORE_DIR)/%.cpp,$(BUILD)/arm/%.o,$(CORE_SRC))

.PHONY: all test cross lib clean
all: test cross lib

$(BUILD)/host/fw_tests: $(CORE_SRC) $(CORE_HDR) $(TEST_SRC) $(TEST_HDR) protocol/vectors.json
	@mkdir -p $(dir $@)
	$(CXX) $(HOST_FLAGS) -Itests -DVECTORS_PATH='"$(CURDIR)/protocol/vectors.json"' \
	    $(CORE_SRC) $(TEST_SRC) -o $@

test: $(BUILD)/host/fw_tests
	$(BUILD)/host/fw_tests

$(BUILD)/arm/%.o: $(CORE_DIR)/%.cpp $(CORE_HDR)
	@mkdir -p $(dir $@)
	$(ARM_CXX) $(ARM_FLAGS) -c $< -o $@

$(BUILD)/arm/libmecanav_core.a: $(ARM_OBJ)
	$(ARM_AR) rcs $@ $^

cross: $(BUILD)/arm/libmecanav_core.a
	arm-none-eabi-size $(ARM_OBJ)

$(BUILD)/libmecanav_fw.so: $(CORE_SRC) $(CORE_HDR) host/fw_capi.cpp host/fw_capi.h
	@mkdir -p $(dir $@)
	$(CXX) $(HOST_FLAGS) -fPIC -shared -fvisibility=hidden \
	    -Ihost $(CORE_SRC) host/fw_capi.cpp -o $@

lib: $(BUILD)/libmecanav_fw.so

clean:
	rm -rf $(BUILD)
