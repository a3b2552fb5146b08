/* The MN's motor service on the host port (docs/host.md; datagrams: software/host/protocol.py
 * -> host_proto.h, generated on every build). */
#ifndef PL_HOST_H
#define PL_HOST_H
#include <stdint.h>

#define HOST_OK (-1)                    /* host_parse: accepted */

struct host_cmd {
	uint32_t seq;
	uint8_t count, feedback_every;
	uint16_t watchdog_ms;
};

struct host_entry {
	uint8_t node, motor, mode;
	int32_t setpoint;
};

/* protocol.parse_command's rules, in its order: HOST_OK (and *cmd filled) or the reason
 * (enum host_reject). have_last = 0: any seq is taken; nodes: the configured CN ids. */
int host_parse(const uint8_t *d, int len, int have_last, uint32_t last_seq,
	       const uint8_t *nodes, int nnodes, struct host_cmd *cmd);
/* Entry k of a datagram host_parse accepted. */
void host_entry(const uint8_t *d, int k, struct host_entry *e);

struct host_sdo {
	uint8_t op, node, width, sub;
	uint16_t index;
	uint32_t tag;
	uint64_t value;
};

/* protocol.parse_sdo_request's rules (the magic already checked by the caller): HOST_OK (and
 * *q filled) or the reason (enum host_sdo_reject). */
int host_sdo_parse(const uint8_t *d, int len, const uint8_t *nodes, int nnodes,
		   struct host_sdo *q);

void host_poll(void);                   /* MN loop: one CSR read when nothing is there */
int host_show(void);                    /* console `pl host` */
#endif
