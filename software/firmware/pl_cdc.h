/* The MN's concise configuration (.cdc): see pl_cdc.c. */
#ifndef PL_CDC_H
#define PL_CDC_H
#include <stdint.h>

#define CDC_NODES 8
struct cdc_node {
	uint8_t id, has_date, has_time;
	uint32_t assignment;            /* 0x1F81/<id>: bit 0 = the node exists (boot it) */
	const uint8_t *dcf;             /* 0x1F22/<id>: its concise DCF (in the loaded file) */
	uint32_t dcf_entries;
	uint32_t conf_date, conf_time;  /* 0x1F26 / 0x1F27: expected 0x1020/1, /2 */
	uint16_t preq_limit, pres_limit;   /* 0x1F8B / 0x1F8D: its PReq / PRes payload */
};

/* One SDO transfer of a CN's configuration: a write, or a verify read of expect. */
struct cdc_xfer { uint8_t write; uint16_t index; uint8_t sub; uint64_t value; int size;
		  uint8_t verify; uint32_t expect; };

void cdc_clear(void);
int cdc_append_hex(const char *hex);        /* -1: not hex, or the 4 KiB buffer is full */
int cdc_finish(char *err, int errlen);      /* parse + check; -1 with the reason in err */
int cdc_loaded(void);
uint32_t cdc_cycle_us(void);                /* its 0x1006 (0: none) */
uint32_t cdc_bytes(void);
int cdc_node_count(void);
const struct cdc_node *cdc_node_at(int i);
const struct cdc_node *cdc_node(uint8_t id);
int cdc_transfer(uint8_t id, uint32_t cycle, unsigned k, struct cdc_xfer *x);
void cdc_show(void);
#endif
