/* Object dictionary of the node: a static table of (index, subindex) -> variable. */
#ifndef OD_H
#define OD_H
#include <stdint.h>
#include "pl_defs.h"

enum { OD_RO = 0, OD_RW = 1 };

struct od_entry {
	uint16_t index;
	uint8_t sub;
	uint8_t size;      /* bytes: 1, 2 or 4 */
	uint8_t access;
	void *data;
	const char *name;
};

/* Motor objects. In a build with MyoControl, motors 0..MYOCONTROL_SETPOINT_COUNT-1 are
 * MyoControl's: the CN (pl_cn.c) writes each PReq's setpoint/mode to its registers and fills
 * the PRes fields from its measurements. Motors beyond the hardware's count, and all motors in
 * a build without MyoControl, are plain OD variables driven by the placeholder "motor model"
 * (feedback derived from the setpoints). */
struct od_motor {
	int32_t setpoint;      /* 0x6000/m (PReq) */
	uint8_t mode;          /* 0x6001/m (PReq): 0 position, 1 velocity, 2 displacement, 3 pwm */
	int32_t position;      /* 0x6100/m (PRes) */
	int16_t velocity;      /* 0x6101/m */
	int16_t displacement;  /* 0x6102/m */
	int16_t current;       /* 0x6103/m */
	uint16_t status;       /* 0x6104/m */
};

struct od_vars {
	uint32_t device_type;      /* 0x1000 */
	uint8_t error_register;    /* 0x1001 */
	uint32_t cycle_len_us;     /* 0x1006 NMT_CycleLen_U32 */
	uint8_t identity_count;    /* 0x1018/0 */
	uint32_t vendor_id, product_code, revision, serial;   /* 0x1018/1..4 */
	uint32_t loss_of_soc_tolerance_ns;  /* 0x1C14 */
	uint32_t feature_flags;    /* 0x1F82 */
	uint8_t node_id;           /* 0x1F93/1 */
	uint8_t nmt_state;         /* 0x1F8C */
	uint32_t basic_eth_timeout_us;      /* 0x1F99 */
	uint8_t motor_count;       /* 0x6000..0x6104 /0 */
	struct od_motor motor[PL_MOTORS];
};
extern struct od_vars od;

void od_init(uint8_t node_id);
const struct od_entry *od_find(uint16_t index, uint8_t sub, int *index_exists);
/* SDO-style access; return 0 or an abort code. */
uint32_t od_read(uint16_t index, uint8_t sub, uint32_t *value, int *size);
uint32_t od_write(uint16_t index, uint8_t sub, uint32_t value, int size);
#endif
