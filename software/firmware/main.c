/* Roboy SoC firmware entry: banner, then the console shell; the POWERLINK node (pl.c) is
 * polled between keystrokes so the cycle keeps running while the console is used. */
#include <stdio.h>

#include <generated/csr.h>
#include <irq.h>
#include <libbase/uart.h>

#include "pl.h"
#include "shell.h"

int main(void)
{
#ifdef CONFIG_CPU_HAS_INTERRUPT
	irq_setmask(0);
	irq_setie(1);
#endif
	uart_init();
	printf("\nroboy-soc firmware " FW_VERSION "\n");
	printf("type 'help' for commands\n");
#ifdef CSR_PLSTRAP_BASE
	/* a CN of the multi-node model (targets/plnet.py) has no one at its console: its node id
	 * comes from strap pins, as on a board with an id switch */
	if (plstrap_node_read()) {
		cn_start(plstrap_node_read());
		printf("POWERLINK CN %u (strap)\n", (unsigned)plstrap_node_read());
	}
#endif
	fputs(SHELL_PROMPT, stdout);
	for (;;) {
		shell_poll();
		pl_poll();
	}
	return 0;
}
