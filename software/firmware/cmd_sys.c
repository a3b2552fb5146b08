/* System commands: version, uptime, regs. */
#include <stdio.h>
#include <string.h>

#include <generated/csr.h>
#include <generated/soc.h>
#include <libbase/uart.h>

#include "regtable.h"
#include "shell.h"
#include "sys.h"

/* picolibc's integer printf has no %llu: format 64-bit values by hand. */
const char *fmt_u64(char buf[21], uint64_t v)
{
	char *p = buf + 20;
	*p = 0;
	do {
		*--p = '0' + v % 10;
		v /= 10;
	} while (v);
	return p;
}

uint64_t sys_cycles(void)
{
	timestamp_latch_write(1);
	return timestamp_value_read();
}

/* version and uptime take no arguments: a stray one is a typo, said as such */
static int no_args(int argc, char **argv)
{
	if (argc == 1)
		return 0;
	printf("error: %s takes no arguments\n", argv[0]);
	return -1;
}

static int cmd_version(int argc, char **argv)
{
	if (no_args(argc, argv))
		return SHELL_REPORTED;
	printf("roboy-soc firmware %s, built " __DATE__ " " __TIME__ "\n", FW_VERSION);
	printf("ident: %s\n", CONFIG_IDENTIFIER);
	printf("cpu: %s @ %u Hz\n", CONFIG_CPU_HUMAN_NAME, (unsigned)timestamp_clk_hz_read());
	return SHELL_OK;
}
SHELL_COMMAND(version, "firmware version, SoC identifier, CPU and clock", cmd_version);

static int cmd_uptime(int argc, char **argv)
{
	if (no_args(argc, argv))
		return SHELL_REPORTED;
	uint64_t c = sys_cycles();
	uint32_t hz = timestamp_clk_hz_read();
	uint64_t ms = c / (hz / 1000);
	char buf[21];
	printf("uptime: %u.%03u s (%s cycles)\n", (unsigned)(ms / 1000), (unsigned)(ms % 1000),
	       fmt_u64(buf, c));
	return SHELL_OK;
}
SHELL_COMMAND(uptime, "time since reset (from the timestamp core)", cmd_uptime);

static int cmd_regs(int argc, char **argv)
{
	const char *filter = argc > 1 ? argv[1] : "";
	int shown = 0;
	if (argc > 2) {
		printf("usage: regs [prefix]\n");
		return SHELL_REPORTED;
	}
	for (int i = 0; i < REGTABLE_LEN; i++) {
		const struct regdesc *r = &regtable[i];
		/* a row with a count stands for registers <name>0 .. <name><count-1> */
		for (unsigned k = 0; k < (r->count ? r->count : 1u); k++) {
			char name[48];
			unsigned long addr = r->addr + 4ul * r->words * k;
			if (r->count)
				snprintf(name, sizeof(name), "%s%u", r->name, k);
			else
				snprintf(name, sizeof(name), "%s", r->name);
			if (strncmp(name, filter, strlen(filter)))
				continue;
			printf("0x%08lx %-32s %s 0x", addr, name, r->ro ? "ro" : "rw");
			for (int w = 0; w < r->words; w++)
				printf("%08lx", (unsigned long)csr_read_simple(addr + 4 * w));
			printf("\n");
			shown++;
		}
	}
	if (!shown) {
		printf("error: no register starts with '%s'\n", filter);
		return SHELL_REPORTED;
	}
	return SHELL_OK;
}
SHELL_COMMAND(regs, "[prefix] dump CSRs (name, address, access, value)", cmd_regs);
