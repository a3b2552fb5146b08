/* Object dictionary of the node: the table (index, subindex) -> variable is generated from
 * software/powerlink/od.py (od_table.h, built by the Makefile), with the XDD device
 * description and the docs table, so the three always agree. */
#ifndef OD_H
#define OD_H
#include <stdint.h>
#include "pl_defs.h"

enum { OD_U8, OD_U16, OD_U32, OD_U64, OD_I16, OD_I32 };     /* od.py TYPES */
enum { OD_CONST, OD_RO, OD_RW };
enum { OD_PDO_NO, OD_PDO_RPDO, OD_PDO_TPDO };                /* may be mapped into PReq / PRes */

/* A row of the generated table: one sub-object, or a run of an array's sub-objects whose
 * variables are `stride` bytes apart (motor[k].setpoint, map[k]): 63 rows, not 266, in ROM. */
struct od_entry {
	uint16_t index;
	uint8_t sub, count;        /* sub-objects sub .. sub + count - 1 */
	uint8_t type;
	uint8_t size;              /* bytes: 1, 2, 4 or 8 */
	uint8_t access;
	uint8_t pdo;
	uint8_t nodeid_default;    /* default = the node id */
	uint8_t stride;
	void *data;                /* the first sub's variable; 0: a constant (reads: default) */
	uint32_t def_lo, def_hi;   /* the default of each sub (two words: no 8-byte padding) */
	const uint64_t *defs;      /* ... or one default per sub (mapping arrays) */
};

/* One sub-object, resolved from its row. */
struct od_ref {
	uint16_t index;
	uint8_t sub, type, size, access, pdo;
	void *data;
	uint64_t def;
};

/* Motor objects. In a build with MyoControl, motors 0..MYOCONTROL_SETPOINT_COUNT-1 are
 * MyoControl's: the CN (pl_cn.c) writes each PReq's setpoint/mode to its registers and fills
 * the PRes fields from its measurements. Motors beyond the hardware's count, and all motors in
 * a build without MyoControl, are plain OD variables driven by the placeholder "motor model"
 * (feedback derived from the setpoints). */
struct od_motor {
	int32_t setpoint;      /* 0x6000/m (RPDO) */
	uint8_t mode;          /* 0x6001/m (RPDO): 0 position, 1 velocity, 2 displacement, 3 pwm */
	int32_t position;      /* 0x6100/m (TPDO) */
	int16_t velocity;      /* 0x6101/m */
	int16_t displacement;  /* 0x6102/m */
	int16_t current;       /* 0x6103/m */
	uint16_t status;       /* 0x6104/m */
};

#define OD_PDO_ENTRIES 64      /* od.py RPDO_ENTRIES / TPDO_ENTRIES (checked in od_table.h) */
struct od_pdo_comm { uint8_t node_id, version; };                    /* 0x1400 / 0x1800 */
struct od_pdo_map { uint8_t count; uint64_t map[OD_PDO_ENTRIES]; };  /* 0x1600 / 0x1A00 */
struct od_threshold { uint32_t cumulative, count, threshold; };      /* 0x1C0B/0x1C0D/0x1C0F */

struct od_vars {
	uint32_t device_type;      /* 0x1000 */
	uint8_t error_register;    /* 0x1001 */
	uint32_t cycle_len_us;     /* 0x1006 NMT_CycleLen_U32 */
	uint32_t vendor_id, product_code, revision, serial;   /* 0x1018/1..4 */
	uint32_t conf_date, conf_time;                        /* 0x1020/1..2 */
	struct od_pdo_comm rpdo_comm, tpdo_comm;
	struct od_pdo_map rpdo, tpdo;
	struct od_threshold loss_soc, loss_preq, crc_error;
	uint32_t loss_of_soc_tolerance_ns;  /* 0x1C14 */
	uint32_t feature_flags;    /* 0x1F82 */
	uint8_t node_id;           /* 0x1F93/1 */
	uint8_t nmt_state;         /* 0x1F8C */
	uint16_t preq_limit, pres_limit;   /* 0x1F98/4, /5 PReq/PResActPayloadLimit (bytes) */
	uint8_t multipl_cycle_cnt; /* 0x1F98/7 */
	uint16_t async_mtu;        /* 0x1F98/8 */
	uint32_t basic_eth_timeout_us;      /* 0x1F99 */
	struct od_motor motor[PL_MOTORS];
};
extern struct od_vars od;

void od_init(uint8_t node_id);
/* 0: found (r filled), else the abort code (no object / no sub-index) */
uint32_t od_find(uint16_t index, uint8_t sub, struct od_ref *r);
uint64_t od_get(const struct od_ref *r);
/* SDO-style access; return 0 or an abort code. */
uint32_t od_read(uint16_t index, uint8_t sub, uint64_t *value, int *size);
uint32_t od_write(uint16_t index, uint8_t sub, uint64_t value, int size);
/* Lists every entry (console `pl od`): index/sub, type, access, PDO, value. */
void od_list(void);

/* PDO mapping (pl_pdo.c). A write to a mapping or payload-limit object is checked first
 * (DS 301 rules; returns an abort code, and the value is then not stored) and the mapping
 * compiled when sub 0 switches it on. */
uint32_t pdo_check_write(const struct od_ref *r, uint64_t value);
void pdo_init(void);           /* compiles the mappings in the OD (after od_init) */
/* PReq payload -> RPDO-mapped objects: entries that lie wholly inside size bytes are
 * applied; returns the motors (bit m) that got a value, *missing = entries beyond size. */
uint32_t pdo_rx_apply(const uint8_t *payload, int size, int *missing);
int pdo_tx_build(uint8_t *payload);   /* TPDO-mapped objects -> PRes payload; its size */
int pdo_rx_bytes(void);
int pdo_tx_bytes(void);
void pdo_show(void);           /* console `pl pdo` */
#endif
