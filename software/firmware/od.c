/* The object dictionary: the generated table (od_table.h, from software/powerlink/od.py)
 * over the variables of struct od_vars. */
#include <stdio.h>
#include <string.h>

#include "od.h"

struct od_vars od;

#include "od_table.h"

uint64_t od_get(const struct od_entry *e)
{
	if (!e->data)
		return e->def;
	switch (e->size) {
	case 1:  return *(uint8_t *)e->data;
	case 2:  return *(uint16_t *)e->data;
	case 4:  return *(uint32_t *)e->data;
	default: return *(uint64_t *)e->data;
	}
}

static void put(const struct od_entry *e, uint64_t v)
{
	switch (e->size) {
	case 1:  *(uint8_t *)e->data = v; break;
	case 2:  *(uint16_t *)e->data = v; break;
	case 4:  *(uint32_t *)e->data = v; break;
	default: *(uint64_t *)e->data = v; break;
	}
}

void od_init(uint8_t node_id)
{
	memset(&od, 0, sizeof(od));
	for (int i = 0; i < OD_TABLE_LEN; i++)
		if (od_table[i].data)
			put(&od_table[i], od_table[i].nodeid_default ? node_id : od_table[i].def);
	pdo_init();
}

const struct od_entry *od_find(uint16_t index, uint8_t sub, int *index_exists)
{
	*index_exists = 0;
	for (int i = 0; i < OD_TABLE_LEN; i++) {
		if (od_table[i].index != index)
			continue;
		*index_exists = 1;
		if (od_table[i].sub == sub)
			return &od_table[i];
	}
	return 0;
}

uint32_t od_read(uint16_t index, uint8_t sub, uint64_t *value, int *size)
{
	int idx;
	const struct od_entry *e = od_find(index, sub, &idx);
	if (!e)
		return idx ? ABORT_NO_SUBINDEX : ABORT_NO_OBJECT;
	*size = e->size;
	*value = od_get(e);
	return 0;
}

uint32_t od_write(uint16_t index, uint8_t sub, uint64_t value, int size)
{
	int idx;
	const struct od_entry *e = od_find(index, sub, &idx);
	if (!e)
		return idx ? ABORT_NO_SUBINDEX : ABORT_NO_OBJECT;
	if (e->access != OD_RW)
		return ABORT_READ_ONLY;
	if (size != e->size)
		return ABORT_LENGTH;
	uint32_t abort = pdo_check_write(e, value);
	if (abort)
		return abort;
	put(e, value);
	return 0;
}

void od_list(void)
{
	static const char *const type[] = {"U8", "U16", "U32", "U64", "I16", "I32"};
	static const char *const access[] = {"const", "ro", "rw"};
	static const char *const pdo[] = {"no", "RPDO", "TPDO"};
	for (int i = 0; i < OD_TABLE_LEN; i++) {
		const struct od_entry *e = &od_table[i];
		uint64_t v = od_get(e);
		printf("0x%04x/%u %s %s %s 0x%08x%08x %s\n", e->index, e->sub, type[e->type],
		       access[e->access], pdo[e->pdo], (unsigned)(v >> 32), (unsigned)v, e->name);
	}
}
