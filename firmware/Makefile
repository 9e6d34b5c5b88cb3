# The crepitus firmware: the host shared library and the STM32F405 ELF.
#   make            both
#   make host       build/host/libcrepitus_fw.so (for backend/hardware/firmware_core.py)
#   make stm32f4    build/stm32f4/crepitus.elf (real board)
#   make qemu       build/qemu/crepitus.elf (netduinoplus2 in QEMU, with the test-only plant)
#   make fuzz       build/fuzz/fuzz_frames (ASan + UBSan random-frame driver) and
#                   build/fuzz/fuzz_components (the render-model loader and step)
#   make bench      build/bench/crepitus_bench.elf (step cost in QEMU -icount)
#   make bench-model  the same rendering a component model (build/bench_model/bench_model.h)
CC ?= cc
ARM_CC := arm-none-eabi-gcc
ARM_SIZE := arm-none-eabi-size
WARN := -std=c11 -Wall -Wextra -Werror -Wshadow -Wdouble-promotion -Wstrict-prototypes \
        -Wmissing-prototypes -Wno-missing-prototypes
CORE := core/model.c core/components.c core/actuator.c core/wire.c core/messages.c \
        core/firmware.c
HDRS := hal.h $(wildcard core/*.h)
ARM_FLAGS := -mcpu=cortex-m4 -mthumb -mfloat-abi=hard -mfpu=fpv4-sp-d16 -O2 -ffunction-sections \
             -fdata-sections -ffreestanding -fno-math-errno -fsingle-precision-constant
ARM_LD := -nostartfiles -Wl,--gc-sections -specs=nano.specs -specs=nosys.specs \
          -T ports/stm32f4/stm32f405.ld
STM32 := ports/stm32f4/startup.c ports/stm32f4/board.c

.PHONY: all host stm32f4 qemu fuzz bench bench-model clean
all: host stm32f4 qemu

host: build/host/libcrepitus_fw.so
stm32f4: build/stm32f4/crepitus.elf
qemu: build/qemu/crepitus.elf
fuzz: build/fuzz/fuzz_frames build/fuzz/fuzz_components
bench: build/bench/crepitus_bench.elf

# -ffp-contract=off: the host knee (ports/host/host_knee.c) equals the Python plant to the bit.
HOST := ports/host/host_port.c ports/host/host_knee.c
build/host/libcrepitus_fw.so: $(CORE) $(HOST) ports/host/host_knee.h $(HDRS)
	@mkdir -p $(@D)
	$(CC) $(WARN) -O2 -fPIC -shared -fvisibility=hidden -fno-math-errno -ffp-contract=off -o $@ \
	    $(CORE) $(HOST) -lm

build/stm32f4/crepitus.elf: $(CORE) $(STM32) ports/stm32f4/*.h ports/stm32f4/stm32f405.ld $(HDRS)
	@mkdir -p $(@D)
	$(ARM_CC) $(WARN) $(ARM_FLAGS) $(ARM_LD) -Wl,-Map=$(@D)/crepitus.map -o $@ $(CORE) $(STM32) -lm
	$(ARM_SIZE) $@

build/qemu/crepitus.elf: $(CORE) $(STM32) ports/stm32f4/*.h ports/stm32f4/stm32f405.ld $(HDRS)
	@mkdir -p $(@D)
	$(ARM_CC) $(WARN) $(ARM_FLAGS) -DCR_QEMU=1 $(ARM_LD) -o $@ $(CORE) $(STM32) -lm
	$(ARM_SIZE) $@

build/bench/crepitus_bench.elf: $(CORE) $(STM32) ports/stm32f4/*.h ports/stm32f4/stm32f405.ld $(HDRS) Makefile
	@mkdir -p $(@D)
	$(ARM_CC) $(WARN) $(ARM_FLAGS) -DCR_QEMU=1 -DCR_BENCH=1 -DCR_TICK_HZ=10000u $(ARM_LD) -o $@ $(CORE) $(STM32) -lm

# The same benchmark rendering a component model: build/bench_model/bench_model.h (its
# RENDER_MODEL parts) is written by benchmarks/firmware.py before it runs this target.
bench-model: build/bench_model/crepitus_bench.elf
build/bench_model/crepitus_bench.elf: $(CORE) $(STM32) ports/stm32f4/*.h ports/stm32f4/stm32f405.ld $(HDRS) Makefile build/bench_model/bench_model.h
	$(ARM_CC) $(WARN) $(ARM_FLAGS) -DCR_QEMU=1 -DCR_BENCH=1 -DCR_BENCH_MODEL=1 -DCR_TICK_HZ=10000u \
	    -Ibuild/bench_model $(ARM_LD) -o $@ $(CORE) $(STM32) -lm

build/fuzz/fuzz_frames: $(CORE) tests/fuzz_frames.c $(HDRS)
	@mkdir -p $(@D)
	$(CC) $(WARN) -O1 -g -fsanitize=address,undefined -fno-sanitize-recover=all \
	    -o $@ $(CORE) tests/fuzz_frames.c -lm

build/fuzz/fuzz_components: $(CORE) tests/fuzz_components.c $(HDRS)
	@mkdir -p $(@D)
	$(CC) $(WARN) -O1 -g -fsanitize=address,undefined -fno-sanitize-recover=all \
	    -o $@ $(CORE) tests/fuzz_components.c -lm

clean:
	rm -rf build
