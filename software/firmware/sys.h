#ifndef SYS_H
#define SYS_H
#include <stdint.h>
/* sys-clock cycles since reset (64-bit timestamp core, latched read). */
uint64_t sys_cycles(void);
/* Decimal text of v in buf (>= 21 bytes); returns the first digit. */
const char *fmt_u64(char buf[21], uint64_t v);
#endif
