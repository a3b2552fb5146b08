/* The object dictionary: the generated table (od_table.h, from software/powerlink/od.py)
 * over the variables of struct od_vars. */
#include <stdio.h>
#include <string.h>

#include "od.h"

struct od_vars od;

#include "od_table.h"

uint64_t od_get(const struct od_ref *r)
{
	if (!r->data)
		return r->def;
	switch (r->size) {
	case 1:  return *(uint8_t *)r->data;
	case 2:  return *(uint16_t *)r->data;
	case 4:  return *(uint32_t *)r->data;
	default: return *(uint64_t *)r->data;
	}
}

static void put(const struct od_ref *r, uint64_t v)
{
	switch (r->size) {
	case 1:  *(uint8_t *)r->data = v; break;
	case 2:  *(uint16_t *)r->data = v; break;
	case 4:  *(uint32_t *)r->data = v; break;
	default: *(uint64_t *)r->data = v; break;
	}
}

static void resolve(const struct od_entry *e, unsigned k, uint8_t node_id, struct od_ref *r)
{
	r->index = e->index;
	r->sub = e->sub + k;
	r->type = e->type;
	r->size = e->size;
	r->access = e->access;
	r->pdo = e->pdo;
	r->data = e->data ? (uint8_t *)e->data + k * e->stride : 0;
	r->def = e->nodeid_default ? node_id : e->defs ? e->defs[k] :
		 (uint64_t)e->def_hi << 32 | e->def_lo;
}

void od_init(uint8_t node_id)
{
	struct od_ref r;
	memset(&od, 0, sizeof(od));
	for (int i = 0; i < OD_TABLE_LEN; i++)
		for (unsigned k = 0; od_table[i].data && k < od_table[i].count; k++) {
			resolve(&od_table[i], k, node_id, &r);
			put(&r, r.def);
		}
	pdo_init();
}

/* The rows are sorted by index and sub: a binary search for the index's first row (the CN
 * compiles its 84 default mapping entries at every reset, in a simulation at ~1 % speed). */
uint32_t od_find(uint16_t index, uint8_t sub, struct od_ref *r)
{
	int lo = 0, hi = OD_TABLE_LEN;
	while (lo < hi) {
		int mid = (lo + hi) / 2;
		if (od_table[mid].index < index)
			lo = mid + 1;
		else
			hi = mid;
	}
	if (lo == OD_TABLE_LEN || od_table[lo].index != index)
		return ABORT_NO_OBJECT;
	for (; lo < OD_TABLE_LEN && od_table[lo].index == index; lo++) {
		const struct od_entry *e = &od_table[lo];
		if (sub >= e->sub && sub < e->sub + e->count) {
			resolve(e, sub - e->sub, od.node_id, r);
			return 0;
		}
	}
	return ABORT_NO_SUBINDEX;
}

uint32_t od_read(uint16_t index, uint8_t sub, uint64_t *value, int *size)
{
	struct od_ref r;
	uint32_t abort = od_find(index, sub, &r);
	if (abort)
		return abort;
	*size = r.size;
	*value = od_get(&r);
	return 0;
}

uint32_t od_write(uint16_t index, uint8_t sub, uint64_t value, int size)
{
	struct od_ref r;
	uint32_t abort = od_find(index, sub, &r);
	if (abort)
		return abort;
	if (r.access != OD_RW)
		return ABORT_READ_ONLY;
	if (size != r.size)
		return ABORT_LENGTH;
	abort = pdo_check_write(&r, value);
	if (abort)
		return abort;
	put(&r, value);
	return 0;
}

void od_list(void)
{
	static const char *const type[] = {"U8", "U16", "U32", "U64", "I16", "I32"};
	static const char *const access[] = {"const", "ro", "rw"};
	static const char *const pdo[] = {"no", "RPDO", "TPDO"};
	struct od_ref r;
	for (int i = 0; i < OD_TABLE_LEN; i++)
		for (unsigned k = 0; k < od_table[i].count; k++) {
			resolve(&od_table[i], k, od.node_id, &r);
			uint64_t v = od_get(&r);
			printf("0x%04x/%u %s %s %s 0x%08x%08x\n", r.index, r.sub, type[r.type],
			       access[r.access], pdo[r.pdo], (unsigned)(v >> 32), (unsigned)v);
		}
}
