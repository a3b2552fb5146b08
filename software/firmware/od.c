/* The object dictionary: mandatory communication objects plus the 12 motors' objects.
 * Motor objects are built at init (12 x 7 entries) to keep the table short in the source. */
#include <stddef.h>
#include <string.h>

#include "od.h"

struct od_vars od;

#define FIXED_ENTRIES 14
#define MOTOR_OBJS 7
static struct od_entry table[FIXED_ENTRIES + MOTOR_OBJS * (PL_MOTORS + 1)];
static int table_len;

static void add(uint16_t index, uint8_t sub, uint8_t size, uint8_t access, void *data,
		const char *name)
{
	table[table_len++] = (struct od_entry){index, sub, size, access, data, name};
}

void od_init(uint8_t node_id)
{
	memset(&od, 0, sizeof(od));
	od.device_type = 0x000F0191;       /* generic I/O device profile */
	od.cycle_len_us = 0;               /* set by the MN over SDO */
	od.identity_count = 4;
	od.vendor_id = 0x00000000;         /* no EPSG vendor id assigned: 0 = unknown */
	od.product_code = 0x52420001;      /* "RB" 1: Roboy FPGA CN */
	od.revision = 0x00010000;
	od.serial = node_id;
	od.loss_of_soc_tolerance_ns = 0;   /* 0: derived from the cycle length (pl_cn.c) */
	od.feature_flags = 0x00000045;     /* isochronous, SDO by ASnd, NMT info services */
	od.node_id = node_id;
	od.basic_eth_timeout_us = 5000000; /* DS 301 default: 5 s */
	od.motor_count = PL_MOTORS;

	table_len = 0;
	add(0x1000, 0, 4, OD_RO, &od.device_type, "NMT_DeviceType_U32");
	add(0x1001, 0, 1, OD_RO, &od.error_register, "ERR_ErrorRegister_U8");
	add(0x1006, 0, 4, OD_RW, &od.cycle_len_us, "NMT_CycleLen_U32");
	add(0x1018, 0, 1, OD_RO, &od.identity_count, "NMT_IdentityObject_REC");
	add(0x1018, 1, 4, OD_RO, &od.vendor_id, "VendorId_U32");
	add(0x1018, 2, 4, OD_RO, &od.product_code, "ProductCode_U32");
	add(0x1018, 3, 4, OD_RO, &od.revision, "RevisionNo_U32");
	add(0x1018, 4, 4, OD_RO, &od.serial, "SerialNo_U32");
	add(0x1C14, 0, 4, OD_RW, &od.loss_of_soc_tolerance_ns, "DLL_CNLossOfSocTolerance_U32");
	add(0x1F82, 0, 4, OD_RO, &od.feature_flags, "NMT_FeatureFlags_U32");
	add(0x1F8C, 0, 1, OD_RO, &od.nmt_state, "NMT_CurrNMTState_U8");
	add(0x1F93, 1, 1, OD_RO, &od.node_id, "NMT_EPLNodeID_REC.NodeID_U8");
	add(0x1F99, 0, 4, OD_RW, &od.basic_eth_timeout_us, "NMT_CNBasicEthernetTimeout_U32");
	static const struct { uint16_t idx; uint8_t size, access; size_t off; const char *name; } m[] = {
		{0x6000, 4, OD_RW, offsetof(struct od_motor, setpoint), "Motor_Setpoint_I32"},
		{0x6001, 1, OD_RW, offsetof(struct od_motor, mode), "Motor_Mode_U8"},
		{0x6100, 4, OD_RO, offsetof(struct od_motor, position), "Motor_Position_I32"},
		{0x6101, 2, OD_RO, offsetof(struct od_motor, velocity), "Motor_Velocity_I16"},
		{0x6102, 2, OD_RO, offsetof(struct od_motor, displacement), "Motor_Displacement_I16"},
		{0x6103, 2, OD_RO, offsetof(struct od_motor, current), "Motor_Current_I16"},
		{0x6104, 2, OD_RO, offsetof(struct od_motor, status), "Motor_Status_U16"},
	};
	for (unsigned int o = 0; o < sizeof(m) / sizeof(m[0]); o++) {
		add(m[o].idx, 0, 1, OD_RO, &od.motor_count, "NumberOfEntries");
		for (int i = 0; i < PL_MOTORS; i++)
			add(m[o].idx, i + 1, m[o].size, m[o].access,
			    (uint8_t *)&od.motor[i] + m[o].off, m[o].name);
	}
}

const struct od_entry *od_find(uint16_t index, uint8_t sub, int *index_exists)
{
	*index_exists = 0;
	for (int i = 0; i < table_len; i++) {
		if (table[i].index != index)
			continue;
		*index_exists = 1;
		if (table[i].sub == sub)
			return &table[i];
	}
	return 0;
}

uint32_t od_read(uint16_t index, uint8_t sub, uint32_t *value, int *size)
{
	int idx;
	const struct od_entry *e = od_find(index, sub, &idx);
	if (!e)
		return idx ? ABORT_NO_SUBINDEX : ABORT_NO_OBJECT;
	*size = e->size;
	*value = e->size == 1 ? *(uint8_t *)e->data :
		 e->size == 2 ? *(uint16_t *)e->data : *(uint32_t *)e->data;
	return 0;
}

uint32_t od_write(uint16_t index, uint8_t sub, uint32_t value, int size)
{
	int idx;
	const struct od_entry *e = od_find(index, sub, &idx);
	if (!e)
		return idx ? ABORT_NO_SUBINDEX : ABORT_NO_OBJECT;
	if (e->access != OD_RW)
		return ABORT_READ_ONLY;
	if (size != e->size)
		return ABORT_LENGTH;
	if (e->size == 1)
		*(uint8_t *)e->data = value;
	else if (e->size == 2)
		*(uint16_t *)e->data = value;
	else
		*(uint32_t *)e->data = value;
	return 0;
}
