# Roboy SoC firmware, built by LiteX's Builder as a software package (python -m soc build/sim):
# make runs in <build>/software/firmware with the SoC's generated variables.
include ../include/generated/variables.mak
include $(SOC_DIRECTORY)/software/common.mak

PYTHON ?= python3
FW_VERSION := $(shell git -C $(FIRMWARE_DIRECTORY) describe --always --dirty 2>/dev/null || echo unknown)
CFLAGS += -I$(FIRMWARE_DIRECTORY) -I. -DFW_VERSION='"$(FW_VERSION)"' -Wall -Werror
# -O2 instead of LiteX's -Os: the POWERLINK MN turns each PRes around into the next PReq in
# software, and code speed is cycle time there (the image stays far below the 64 KiB ROM).
CFLAGS += -O2
# ... except what is not on that path (console commands, the shell, the .cdc, the object
# dictionary, the SDO server, PDO mapping, the virtual Ethernet host and bridge: a few copies
# per frame at most, one frame per async slot): -Os keeps the
# image well inside the 64 KiB ROM with every core in the build (docs/powerlink.md).
SMALL_OBJECTS = pl_cmd.o cmd_sys.o shell.o myo.o lh.o od.o pl_cdc.o pl_sdo.o pl_pdo.o pl_veth.o pl_veth_mn.o
$(SMALL_OBJECTS): CFLAGS += -Os

# Every .c file of the firmware folder is part of the image; a file for a core that a build
# does not have compiles to nothing (guarded by that core's CSR_<CORE>_BASE from csr.h).
OBJECTS = crt0.o $(patsubst %.c,%.o,$(notdir $(wildcard $(FIRMWARE_DIRECTORY)/*.c)))

# The object dictionary: one definition (software/powerlink/od.py) -> the C table compiled
# into od.o, the XDD device description and the docs table (both in the build's docs/).
OD_DIR := $(FIRMWARE_DIRECTORY)/../powerlink
OD_SRC := $(OD_DIR)/od.py $(OD_DIR)/od_gen.py
OD_DOCS_DIR := $(BUILDINC_DIRECTORY)/../../docs
OD_DOCS := $(OD_DOCS_DIR)/roboy_cn.xdd $(OD_DOCS_DIR)/objects.md

all: firmware.bin $(OD_DOCS)

# The register table for `regs` comes from the SoC's csr.json (written before software builds).
regtable.h: $(BUILDINC_DIRECTORY)/../../csr.json $(FIRMWARE_DIRECTORY)/gen_regtable.py
	$(PYTHON) $(FIRMWARE_DIRECTORY)/gen_regtable.py $< $@

cmd_sys.o: regtable.h

od_table.h: $(OD_SRC)
	$(PYTHON) $(OD_DIR)/od_gen.py c $@

$(OD_DOCS_DIR)/roboy_cn.xdd: $(OD_SRC)
	$(PYTHON) $(OD_DIR)/od_gen.py xdd $@

$(OD_DOCS_DIR)/objects.md: $(OD_SRC)
	$(PYTHON) $(OD_DIR)/od_gen.py md $@

od.o: od_table.h

# The host port's datagrams: one definition (software/host/protocol.py) -> host_proto.h
HOST_PROTO := $(FIRMWARE_DIRECTORY)/../host/protocol.py
host_proto.h: $(HOST_PROTO)
	$(PYTHON) $(HOST_PROTO) c $@

pl_host.o pl_cmd.o pl.o: host_proto.h

%.bin: %.elf
	$(OBJCOPY) -O binary $< $@

vpath %.a $(PACKAGES:%=../%)

firmware.elf: $(OBJECTS) $(FIRMWARE_DIRECTORY)/linker.ld
	$(CC) $(LDFLAGS) -T $(FIRMWARE_DIRECTORY)/linker.ld -N -o $@ \
		$(OBJECTS) \
		$(PACKAGES:%=-L$(BUILD_DIR)/software/%) \
		$(LIBS:lib%=-L../lib%) \
		-Wl,--whole-archive \
		-Wl,--gc-sections \
		-Wl,-Map,$@.map \
		$(LIBS:lib%=-l%)

-include $(OBJECTS:.o=.d)

VPATH = $(FIRMWARE_DIRECTORY):$(CPU_DIRECTORY)

%.o: %.c
	$(compile)

%.o: %.S
	$(assemble)

clean:
	$(RM) $(OBJECTS) *.d regtable.h od_table.h host_proto.h firmware.elf firmware.bin firmware.elf.map

.PHONY: all clean
