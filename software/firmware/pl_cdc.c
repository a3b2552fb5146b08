/* The MN's concise configuration (.cdc, written by software/powerlink/cdc.py or
 * openCONFIGURATOR): loaded over the console (`pl cdc clear`, `pl cdc hex <bytes>`...,
 * `pl cdc done`), checked once, then used at each CN's boot (pl_mn.c, step sdo): its concise
 * DCF (0x1F22/<node>) written entry by entry in file order, then 0x1020/1 and /2 read back
 * and compared with the MN's 0x1F26/0x1F27/<node> (the configuration is verified); 0x1F8B
 * sets the size of the MN's PReq to it, 0x1F81 which nodes `pl mn` boots.
 * Layout (little-endian): u32 entries, then per entry u16 index, u8 sub, u32 size, data. */
#include <generated/csr.h>
#ifdef CSR_ETHMAC_BASE
#include <stdio.h>
#include <string.h>

#include "pl.h"
#include "pl_cdc.h"

#define CDC_MAX 4096
static uint8_t buf[CDC_MAX];
static uint32_t len;
static int loaded;
static struct cdc_node nodes[CDC_NODES];
static int nnodes;
static uint32_t cycle_us;

void cdc_clear(void)
{
	len = 0;
	loaded = 0;
	nnodes = 0;
	cycle_us = 0;
}

static int nibble(char c)
{
	return c >= '0' && c <= '9' ? c - '0' : c >= 'a' && c <= 'f' ? c - 'a' + 10 :
	       c >= 'A' && c <= 'F' ? c - 'A' + 10 : -1;
}

int cdc_append_hex(const char *hex)
{
	loaded = 0;
	for (; hex[0] && hex[1]; hex += 2) {
		int h = nibble(hex[0]), l = nibble(hex[1]);
		if (len == CDC_MAX || h < 0 || l < 0)
			return -1;
		buf[len++] = h << 4 | l;
	}
	return *hex ? -1 : 0;
}

/* Walks one concise DCF: the entry count, then each entry's header within the blob. */
static int walk(const uint8_t *p, uint32_t n, uint32_t *count, char *err, int errlen)
{
	if (n < 4) {
		snprintf(err, errlen, "shorter than its entry count");
		return -1;
	}
	*count = rd32(p);
	uint32_t pos = 4;
	for (uint32_t k = 0; k < *count; k++) {
		if (pos + 7 > n || pos + 7 + rd32(p + pos + 3) > n) {
			snprintf(err, errlen, "entry %u beyond the end", (unsigned)k);
			return -1;
		}
		pos += 7 + rd32(p + pos + 3);
	}
	if (pos != n) {
		snprintf(err, errlen, "%u bytes after the last entry", (unsigned)(n - pos));
		return -1;
	}
	return 0;
}

static struct cdc_node *node(uint8_t id, int add)
{
	for (int i = 0; i < nnodes; i++)
		if (nodes[i].id == id)
			return &nodes[i];
	if (!add || nnodes == CDC_NODES)
		return 0;
	memset(&nodes[nnodes], 0, sizeof(nodes[0]));
	nodes[nnodes].id = id;
	return &nodes[nnodes++];
}

int cdc_finish(char *err, int errlen)
{
	uint32_t count, pos = 4;
	loaded = 0;
	nnodes = 0;
	if (walk(buf, len, &count, err, errlen))
		return -1;
	for (uint32_t k = 0; k < count; k++) {
		uint16_t index = rd16(buf + pos);
		uint8_t sub = buf[pos + 2];
		uint32_t size = rd32(buf + pos + 3);
		const uint8_t *d = buf + pos + 7;
		uint32_t v = size == 1 ? d[0] : size == 2 ? rd16(d) : size >= 4 ? rd32(d) : 0;
		pos += 7 + size;
		struct cdc_node *n = 0;
		if (index >= 0x1F00 && index != 0x1F22 && (sub < 1 || sub > 239))
			continue;                 /* per-node lists: only CN entries matter here */
		switch (index) {
		case 0x1006: cycle_us = v; continue;
		case 0x1F22: case 0x1F26: case 0x1F27: case 0x1F81: case 0x1F8B: case 0x1F8D:
			if (!(n = node(sub, 1))) {
				snprintf(err, errlen, "more than %d CNs", CDC_NODES);
				return -1;
			}
			break;
		default: continue;            /* other MN objects are not used */
		}
		if (index == 0x1F22) {
			uint32_t entries;
			char e[40];
			if (walk(d, size, &entries, e, sizeof(e))) {
				snprintf(err, errlen, "0x1F22/%u: %s", sub, e);
				return -1;
			}
			/* the MN's SDO client sends expedited transfers of 1..8 bytes */
			for (uint32_t j = 0, p = 4; j < entries; j++, p += 7 + rd32(d + p + 3))
				if (rd32(d + p + 3) < 1 || rd32(d + p + 3) > 8) {
					snprintf(err, errlen, "0x1F22/%u: 0x%04x/%u has %u bytes (1..8)", sub,
						 rd16(d + p), d[p + 2], (unsigned)rd32(d + p + 3));
					return -1;
				}
			n->dcf = d;
			n->dcf_entries = entries;
		} else if (index == 0x1F26) {
			n->conf_date = v; n->has_date = 1;
		} else if (index == 0x1F27) {
			n->conf_time = v; n->has_time = 1;
		} else if (index == 0x1F81) {
			n->assignment = v;
		} else if (index == 0x1F8B) {
			n->preq_limit = v;
		} else {
			n->pres_limit = v;
		}
	}
	loaded = 1;
	return 0;
}

int cdc_loaded(void) { return loaded; }
uint32_t cdc_cycle_us(void) { return cycle_us; }
uint32_t cdc_bytes(void) { return len; }
int cdc_node_count(void) { return nnodes; }
const struct cdc_node *cdc_node_at(int i) { return loaded && i < nnodes ? &nodes[i] : 0; }
const struct cdc_node *cdc_node(uint8_t id) { return loaded ? node(id, 0) : 0; }

/* Transfer k of CN id's configuration step: its DCF's entries, then the two verify reads
 * (when the .cdc holds the expected 0x1F26/0x1F27). Without a .cdc for it: only the write of
 * the MN's cycle length (0x1006), as before. */
int cdc_transfer(uint8_t id, uint32_t cycle, unsigned k, struct cdc_xfer *x)
{
	const struct cdc_node *n = cdc_node(id);
	memset(x, 0, sizeof(*x));
	x->write = 1;
	if (!n || !n->dcf) {
		if (k)
			return 0;
		x->index = 0x1006;
		x->value = cycle;
		x->size = 4;
		return 1;
	}
	if (k < n->dcf_entries) {
		uint32_t p = 4;
		for (unsigned j = 0; j < k; j++)
			p += 7 + rd32(n->dcf + p + 3);
		x->index = rd16(n->dcf + p);
		x->sub = n->dcf[p + 2];
		x->size = rd32(n->dcf + p + 3);
		for (int i = x->size - 1; i >= 0; i--)
			x->value = x->value << 8 | n->dcf[p + 7 + i];
		return 1;
	}
	k -= n->dcf_entries;
	if (k == 0 && n->has_date) {
		*x = (struct cdc_xfer){0, 0x1020, 1, 0, 4, 1, n->conf_date};
		return 1;
	}
	if (k <= 1 && n->has_time && (k == 1 || !n->has_date)) {
		*x = (struct cdc_xfer){0, 0x1020, 2, 0, 4, 1, n->conf_time};
		return 1;
	}
	return 0;
}

void cdc_show(void)
{
	printf("cdc: %s, %u bytes, cycle %u us, %d CNs\n", loaded ? "loaded" : "not loaded",
	       (unsigned)len, (unsigned)cycle_us, loaded ? nnodes : 0);
	for (int i = 0; loaded && i < nnodes; i++)
		printf("cdc cn %u: assignment=0x%x dcf_entries=%u preq_limit=%u pres_limit=%u "
		       "conf_date=%u conf_time=%u\n", nodes[i].id, (unsigned)nodes[i].assignment,
		       (unsigned)nodes[i].dcf_entries, nodes[i].preq_limit, nodes[i].pres_limit,
		       (unsigned)nodes[i].conf_date, (unsigned)nodes[i].conf_time);
}
#endif
