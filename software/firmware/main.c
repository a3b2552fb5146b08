/* Roboy SoC firmware entry: banner, then the console shell. */
#include <stdio.h>

#include <irq.h>
#include <libbase/uart.h>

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
	shell_run();
	return 0;
}
