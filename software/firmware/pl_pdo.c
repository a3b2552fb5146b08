/* PDO mapping (DS 301): 0x1600 (RPDO: PReq payload -> objects) and 0x1A00 (TPDO: objects ->
 * PRes payload), entries u64 = length(bits) << 48 | offset(bits) << 32 | sub << 16 | index.
 * A mapping is changed the way DS 301 (and openPOWERLINK's MN) does it: sub 0 = 0 (off), the
 * entries, sub 0 = n (on); switching it on checks every entry and compiles it into the item
 * list the cyclic code walks (no table search per frame). Refusals are SDO abort codes, with
 * the reason in the event log (`pl log`) and `pl pdo`. */
#include <generated/csr.h>
#include <stdio.h>
#include <string.h>

#include "od.h"
#include "pl.h"

/* DS 301 / openPOWERLINK's pdou.c choices of abort code */
#define ABORT_NOT_MAPPABLE   0x06040041u   /* object cannot be mapped (or not this way) */
#define ABORT_PDO_LENGTH     0x06040042u   /* mapping beyond the payload limit (0x1F98/4, /5) */
#define ABORT_PARAM_INCOMPAT 0x06040043u   /* entry / comm. param. written while the PDO is on */
#define ABORT_INTERNAL       0x06040047u   /* the device cannot do it (gateware assist) */
#define ABORT_VALUE_HIGH     0x06090031u
#define ABORT_GENERAL        0x08000000u   /* bit offsets/lengths, a length != the object's */

struct item { void *var; uint16_t off; uint8_t size; int8_t motor; };
struct compiled { int n, bytes; struct item item[OD_PDO_ENTRIES]; };
static struct compiled rx, tx;
static char why[72];           /* the last refusal, for `pl pdo` */

static uint32_t refuse(uint32_t abort, const char *fmt, unsigned a, unsigned b)
{
	snprintf(why, sizeof(why), fmt, a, b);
	pl_log("pdo: %s (abort 0x%08x)", why, (unsigned)abort);
	return abort;
}

/* One mapping entry: the object must exist, be mappable in this direction and have exactly
 * the mapped length (whole bytes, byte-aligned). A null entry (0) maps nothing. */
static uint32_t check_entry(int is_tx, uint64_t m, struct item *it)
{
	uint16_t index = m, off = m >> 32, len = m >> 48;
	uint8_t sub = m >> 16;
	struct od_ref r;
	it->var = 0;
	if (!m)
		return 0;
	if (od_find(index, sub, &r) || !r.data)
		return refuse(ABORT_NO_OBJECT, "0x%04x/%u does not exist", index, sub);
	if (r.pdo != (is_tx ? OD_PDO_TPDO : OD_PDO_RPDO))
		return refuse(ABORT_NOT_MAPPABLE, is_tx ? "0x%04x/%u is not TPDO-mappable" :
			      "0x%04x/%u is not RPDO-mappable", index, sub);
	if ((off | len) & 7 || len != 8 * r.size)
		return refuse(ABORT_GENERAL, "entry of 0x%04x: %u bits, not the object's length",
			      index, len);
	it->var = r.data;
	it->off = off / 8;
	it->size = r.size;
	it->motor = -1;
	if ((uint8_t *)r.data >= (uint8_t *)od.motor &&
	    (uint8_t *)r.data < (uint8_t *)(od.motor + PL_MOTORS))
		it->motor = ((uint8_t *)r.data - (uint8_t *)od.motor) / sizeof(od.motor[0]);
	return 0;
}

/* The gateware assist moves the PReq/PRes payload in its fixed 12-motor layout: it can only
 * run the default mapping (off = 0 is accepted: the standard MN's first step). */
static uint64_t default_of(uint16_t index, uint8_t sub)
{
	struct od_ref r;
	return od_find(index, sub, &r) ? 0 : r.def;
}

static int is_default(const struct od_pdo_map *map, uint16_t index, unsigned n)
{
	if (n != default_of(index, 0))
		return 0;
	for (unsigned k = 1; k <= n; k++)
		if (map->map[k - 1] != default_of(index, k))
			return 0;
	return 1;
}

static uint32_t configure(int is_tx, unsigned n, int is_init)
{
	struct od_pdo_map *map = is_tx ? &od.tpdo : &od.rpdo;
	unsigned limit = is_tx ? od.pres_limit : od.preq_limit;
	uint16_t index = is_tx ? 0x1A00 : 0x1600;
	struct compiled c = {0, 0, {{0}}};
	if (n > OD_PDO_ENTRIES)
		return refuse(ABORT_VALUE_HIGH, "0x%04x/0 = %u: more entries than it has", index, n);
#ifdef CSR_PL_CN_BASE
	if (n && !is_init && !is_default(map, index, n))
		return refuse(ABORT_INTERNAL, "0x%04x: the gateware assist takes only the default "
			      "%u-entry mapping", index, (unsigned)default_of(index, 0));
#else
	(void)is_default;
	(void)is_init;
#endif
	for (unsigned k = 0; k < n; k++) {
		struct item *it = &c.item[c.n];
		uint32_t abort = check_entry(is_tx, map->map[k], it);
		if (abort)
			return abort;
		if (!it->var)
			continue;
		if (it->off + it->size > (int)limit)
			return refuse(ABORT_PDO_LENGTH, "0x%04x: mapping ends beyond the %u-byte limit",
				      index, limit);
		if (it->off + it->size > c.bytes)
			c.bytes = it->off + it->size;
		c.n++;
	}
	if (is_tx)
		tx = c;
	else
		rx = c;
	return 0;
}

uint32_t pdo_check_write(const struct od_ref *e, uint64_t v)
{
	int is_tx = e->index == 0x1A00 || e->index == 0x1800;
	const struct od_pdo_map *map = is_tx ? &od.tpdo : &od.rpdo;
	struct item it;
	switch (e->index) {
	case 0x1600:
	case 0x1A00:
		if (e->sub == 0)
			return configure(is_tx, v, 0);
		if (map->count)
			return refuse(ABORT_PARAM_INCOMPAT, "0x%04x/%u written while sub 0 != 0",
				      e->index, e->sub);
		return check_entry(is_tx, v, &it);
	case 0x1400:
	case 0x1800:
		if (map->count)
			return refuse(ABORT_PARAM_INCOMPAT, "0x%04x/%u written while the mapping is on",
				      e->index, e->sub);
		return 0;
	case 0x1F98:
		if ((e->sub == 4 || e->sub == 5) && v > PL_MAX_PAYLOAD)
			return refuse(ABORT_VALUE_HIGH, "0x1F98/%u = %u: above 1490", e->sub, v);
		if (e->sub == 4 && v < (uint64_t)rx.bytes)
			return refuse(ABORT_PDO_LENGTH, "0x1F98/4 = %u: below the RPDO's %u bytes",
				      v, rx.bytes);
		if (e->sub == 5 && v < (uint64_t)tx.bytes)
			return refuse(ABORT_PDO_LENGTH, "0x1F98/5 = %u: below the TPDO's %u bytes",
				      v, tx.bytes);
		return 0;
	}
	return 0;
}

void pdo_init(void)
{
	rx.n = rx.bytes = tx.n = tx.bytes = 0;
	if (configure(0, od.rpdo.count, 1) || configure(1, od.tpdo.count, 1))
		pl_log("pdo: the default mapping does not compile");   /* od.py is wrong */
	why[0] = 0;
}

int pdo_rx_bytes(void) { return rx.bytes; }
int pdo_tx_bytes(void) { return tx.bytes; }

uint32_t pdo_rx_apply(const uint8_t *p, int size, int *missing)
{
	uint32_t motors = 0;
	*missing = 0;
	for (int i = 0; i < rx.n; i++) {
		const struct item *it = &rx.item[i];
		if (it->off + it->size > size) {
			(*missing)++;
			continue;
		}
		memcpy(it->var, p + it->off, it->size);   /* little-endian CPU, as the wire */
		if (it->motor >= 0)
			motors |= 1u << it->motor;
	}
	return motors;
}

int pdo_tx_build(uint8_t *p)
{
	memset(p, 0, tx.bytes);
	for (int i = 0; i < tx.n; i++)
		memcpy(p + tx.item[i].off, tx.item[i].var, tx.item[i].size);
	return tx.bytes;
}

void pdo_show(void)
{
	printf("rpdo: entries=%u objects=%d bytes=%d limit=%u version=%u\n", od.rpdo.count, rx.n,
	       rx.bytes, od.preq_limit, od.rpdo_comm.version);
	printf("tpdo: entries=%u objects=%d bytes=%d limit=%u version=%u\n", od.tpdo.count, tx.n,
	       tx.bytes, od.pres_limit, od.tpdo_comm.version);
	printf("preq_undersized=%u pdo_version=%u\n", (unsigned)pl.cnt.preq_undersized,
	       (unsigned)pl.cnt.pdo_version);
	printf("last refusal: %s\n", why[0] ? why : "none");
}
