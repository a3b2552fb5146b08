/* Console shell: line editing and a command table filled by SHELL_COMMAND() in any file. */
#ifndef SHELL_H
#define SHELL_H

#define SHELL_PROMPT "roboy> "
#define SHELL_MAX_ARGS 16

struct shell_cmd {
	const char *name;
	const char *help;
	/* argv[0] is the command name; return 0 on success, non-zero prints "error". */
	int (*fn)(int argc, char **argv);
};

/* Registers a command; the linker collects them (section .shell_cmds, see linker.ld). */
#define SHELL_COMMAND(cname, chelp, cfn) \
	static const struct shell_cmd shell_cmd_##cfn \
	__attribute__((used, section(".shell_cmds." #cname))) = { #cname, chelp, cfn }

void shell_run(void);           /* never returns */
void shell_poll(void);          /* non-blocking: handle pending input */
/* +1 for every character the shell handled (echo, command and its output): a POWERLINK cycle
 * missed while it moved was missed because of the console (its output blocks on the UART) */
extern unsigned int shell_activity;
const struct shell_cmd *shell_find(const char *name);
int shell_parse_u32(const char *s, unsigned int *out);

#endif
