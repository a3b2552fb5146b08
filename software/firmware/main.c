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
#endif
	uart_init();
	/* Drop what was typed before the firmware listened (a console that sent newlines while
	 * the SoC booted). LiteX's UART raises its RX event on the RX FIFO *becoming* non-empty,
	 * and uart_init() pops only one character: with two or more waiting, the FIFO never
	 * becomes non-empty again, no RX interrupt ever comes and the console is deaf for good
	 * (seen in the plnet model: `pl mn` got no echo in 180 s). Interrupts are still off, so
	 * the ISR cannot race this. */
	while (!uart_rxempty_read())
		uart_ev_pending_write(UART_EV_RX);
#ifdef CONFIG_CPU_HAS_INTERRUPT
	irq_setie(1);
#endif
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
