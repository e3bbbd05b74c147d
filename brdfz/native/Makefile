# libbrdfz: the C reader of .brdfz archives, and brdfzc.
#
#   make                       libbrdfz.a and brdfzc in $(BUILD) (default: ./build)
#   make shared                libbrdfz.so too (exports only brdfz.h's BRDFZ_API functions)
#   make check                 builds, then reads every test vector of spec/vectors
#   make fuzz                  the fuzz driver, built with ASan and UBSan
#   make BUILD=/tmp/b CC=clang CFLAGS='-O3 -march=native'    out-of-tree, your compiler and flags
#   make CFLAGS='-O1 -g -fsanitize=address,undefined' LDFLAGS=-fsanitize=address,undefined
#
# CC, CFLAGS, LDFLAGS, LDLIBS are yours; the flags the code needs (C99, the include folder, -fPIC,
# hidden visibility) are added separately. The default CFLAGS build portable code: SIMD comes from
# your -march.

SRC_DIR := $(patsubst %/,%,$(dir $(abspath $(lastword $(MAKEFILE_LIST)))))
BUILD ?= build
CFLAGS ?= -O3 -g
LDLIBS ?= -lzstd -lm
VECTORS ?= $(SRC_DIR)/../../spec/vectors
FUZZ_FLAGS ?= -O1 -g -fsanitize=address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer

# -fno-math-errno: sqrtf without errno is one instruction, which lets the evaluator's loops vectorize.
# -fvisibility=hidden: libbrdfz.so exports the BRDFZ_API functions of brdfz.h and nothing else.
REQUIRED := -std=c99 -I$(SRC_DIR)/include -fPIC -fno-math-errno -fvisibility=hidden
WARN := -Wall -Wextra
LIB_SRC := $(wildcard $(SRC_DIR)/src/*.c)
LIB_OBJ := $(patsubst $(SRC_DIR)/src/%.c,$(BUILD)/obj/%.o,$(LIB_SRC))
HEADERS := $(SRC_DIR)/include/brdfz.h $(wildcard $(SRC_DIR)/src/*.h)

.PHONY: all shared check fuzz clean

all: $(BUILD)/libbrdfz.a $(BUILD)/brdfzc

shared: $(BUILD)/libbrdfz.so

$(BUILD)/obj/%.o: $(SRC_DIR)/src/%.c $(HEADERS)
	@mkdir -p $(dir $@)
	$(CC) $(REQUIRED) $(WARN) $(CPPFLAGS) $(CFLAGS) -c $< -o $@

$(BUILD)/libbrdfz.a: $(LIB_OBJ)
	rm -f $@
	$(AR) rcs $@ $^

$(BUILD)/libbrdfz.so: $(LIB_OBJ)
	$(CC) -shared $(LDFLAGS) $^ -o $@ $(LDLIBS)

$(BUILD)/brdfzc: $(SRC_DIR)/tools/brdfzc.c $(BUILD)/libbrdfz.a
	$(CC) $(REQUIRED) $(WARN) $(CPPFLAGS) $(CFLAGS) $(LDFLAGS) $< $(BUILD)/libbrdfz.a -o $@ $(LDLIBS)

$(BUILD)/check_vectors: $(SRC_DIR)/tools/check_vectors.c $(BUILD)/libbrdfz.a
	$(CC) $(REQUIRED) $(WARN) $(CPPFLAGS) $(CFLAGS) $(LDFLAGS) $< $(BUILD)/libbrdfz.a -o $@ $(LDLIBS)

check: all $(BUILD)/check_vectors
	$(BUILD)/check_vectors $(VECTORS)

# the fuzz driver compiles the library's sources itself, with the sanitizers
fuzz: $(BUILD)/fuzz_files

$(BUILD)/fuzz_files: $(SRC_DIR)/fuzz/fuzz_files.c $(LIB_SRC) $(HEADERS)
	@mkdir -p $(BUILD)
	$(CC) $(REQUIRED) $(WARN) $(FUZZ_FLAGS) $(SRC_DIR)/fuzz/fuzz_files.c $(LIB_SRC) -o $@ $(LDFLAGS) $(LDLIBS)

clean:
	rm -rf $(BUILD)/obj $(BUILD)/libbrdfz.a $(BUILD)/libbrdfz.so $(BUILD)/brdfzc $(BUILD)/check_vectors $(BUILD)/fuzz_files
	-rmdir $(BUILD) 2>/dev/null || true
