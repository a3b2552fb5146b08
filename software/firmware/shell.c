/* A small line-oriented shell: reads characters without blocking (so firmware loops can run
 * between keystrokes), echoes, handles backspace, and splits lines at spaces. */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <libbase/console.h>

#include "shell.h"

extern const struct shell_cmd __shell_cmds_start[], __shell_cmds_end[];

static char line[128];
static unsigned int len;

const struct shell_cmd *shell_find(const char *name)
{
	for (const struct shell_cmd *c = __shell_cmds_start; c < __shell_cmds_end; c++)
		if (!strcmp(c->name, name))
			return c;
	return NULL;
}

int shell_parse_u32(const char *s, unsigned int *out)
{
	char *end;
	unsigned long v;
	if (!s || !*s)
		return -1;
	v = strtoul(s, &end, 0);
	if (*end)
		return -1;
	*out = v;
	return 0;
}

static void execute(char *text)
{
	char *argv[SHELL_MAX_ARGS];
	int argc = 0;
	char *tok = strtok(text, " \t");
	while (tok && argc < SHELL_MAX_ARGS) {
		argv[argc++] = tok;
		tok = strtok(NULL, " \t");
	}
	if (tok) {
		printf("error: more than %d arguments\n", SHELL_MAX_ARGS - 1);
		return;
	}
	if (argc == 0)
		return;
	const struct shell_cmd *c = shell_find(argv[0]);
	if (!c) {
		printf("error: unknown command '%s' (try 'help')\n", argv[0]);
		return;
	}
	if (c->fn(argc, argv) != 0)
		printf("error: %s failed\n", argv[0]);
}

unsigned int shell_activity;

void shell_poll(void)
{
	while (readchar_nonblock()) {
		char ch = getchar();
		shell_activity++;
		switch (ch) {
		case '\r':
		case '\n':
			putchar('\n');
			line[len] = 0;
			execute(line);
			len = 0;
			fputs(SHELL_PROMPT, stdout);
			break;
		case 0x7f:
		case 0x08:
			if (len) {
				len--;
				fputs("\x08 \x08", stdout);
			}
			break;
		default:
			if (ch >= 0x20 && len < sizeof(line) - 1) {
				line[len++] = ch;
				putchar(ch);
			}
			break;
		}
	}
}

void shell_run(void)
{
	fputs(SHELL_PROMPT, stdout);
	for (;;)
		shell_poll();
}

static int cmd_help(int argc, char **argv)
{
	for (const struct shell_cmd *c = __shell_cmds_start; c < __shell_cmds_end; c++)
		printf("%-10s %s\n", c->name, c->help);
	return 0;
}
SHELL_COMMAND(help, "list the commands", cmd_help);
