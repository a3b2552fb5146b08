/* POWERLINK (EPSG DS 301) wire constants: offsets from the start of the Ethernet frame,
 * multi-byte fields little-endian except the EtherType. See docs/powerlink.md. */
#ifndef PL_DEFS_H
#define PL_DEFS_H
#include <stdint.h>

#define PL_ETHERTYPE   0x88AB
#define PL_MIN_FRAME   60      /* without FCS: shorter frames are padded */
#define PL_MAX_FRAME   1514
#define PL_MAX_PAYLOAD 1490

/* common header */
#define PL_O_MTYP 14
#define PL_O_DST  15
#define PL_O_SRC  16

enum { MT_SOC = 0x01, MT_PREQ = 0x03, MT_PRES = 0x04, MT_SOA = 0x05, MT_ASND = 0x06 };

/* node ids */
#define PL_NODE_MN    240
#define PL_NODE_DIAG  253
#define PL_NODE_BCAST 255

/* flags (byte 18 of SoC/PReq/PRes/SoA) */
#define FL_MC 0x80
#define FL_PS 0x40
#define FL_MS 0x20
#define FL_EN 0x10
#define FL_EC 0x08
#define FL_EA 0x04
#define FL_ER 0x02
#define FL_RD 0x01

/* SoA RequestedServiceID / ASnd ServiceID */
enum { SV_NONE = 0, SV_IDENT = 1, SV_STATUS = 2, SV_NMTREQ = 3, SV_NMTCMD = 4, SV_SDO = 5,
       SV_UNSPEC = 0xFF };

/* NMT commands */
enum { NMT_START = 0x21, NMT_STOP = 0x22, NMT_PREOP2 = 0x23, NMT_RTO = 0x24,
       NMT_RESET_NODE = 0x28, NMT_RESET_COMM = 0x29, NMT_RESET_CONF = 0x2A,
       NMT_SW_RESET = 0x2B };

/* NMT states as on the wire */
enum { ST_OFF = 0x00, ST_INIT = 0x19, ST_RESET_APP = 0x29, ST_RESET_COMM = 0x39,
       ST_RESET_CONF = 0x79, ST_NOT_ACTIVE = 0x1C, ST_PREOP1 = 0x1D, ST_PREOP2 = 0x5D,
       ST_RTO = 0x6D, ST_OPERATIONAL = 0xFD, ST_STOPPED = 0x4D, ST_BASIC_ETH = 0x1E };

#define PL_EPL_VERSION 0x20

/* SDO over ASnd: sequence layer at 18, command layer at 22 */
#define SDO_O_RSEQ  18
#define SDO_O_SSEQ  19
#define SDO_O_TID   23
#define SDO_O_FLAGS 24
#define SDO_O_CMD   25
#define SDO_O_SEGSZ 26
#define SDO_O_DATA  30
enum { CON_NONE = 0, CON_INIT = 1, CON_VALID = 2, CON_ERROR = 3 };
enum { SDO_WRITE_BY_INDEX = 1, SDO_READ_BY_INDEX = 2 };
#define SDO_FL_RESPONSE 0x80
#define SDO_FL_ABORT    0x40

/* SDO abort codes */
#define ABORT_NO_OBJECT    0x06020000u
#define ABORT_NO_SUBINDEX  0x06090011u
#define ABORT_READ_ONLY    0x06010002u
#define ABORT_LENGTH       0x06070010u
#define ABORT_UNKNOWN_CMD  0x05040001u

/* motor process data (fixed mapping; see docs/powerlink.md) */
#define PL_MOTORS 12
#define PREQ_MOTOR_BYTES 5     /* setpoint i32, mode u8 */
#define PRES_MOTOR_BYTES 12    /* position i32, velocity i16, displacement i16, current i16, status u16 */
#define PREQ_PAYLOAD (PL_MOTORS * PREQ_MOTOR_BYTES)
#define PRES_PAYLOAD (PL_MOTORS * PRES_MOTOR_BYTES)

/* cycle budget (pl_min_cycle_ns): what the MN reserves per cycle */
#define PL_CN_RESPONSE_NS 1000000  /* PReq -> PRes of a firmware CN (IdentResponse ResponseTime) */
#define PL_CN_ASSIST_RESPONSE_NS 1000 /* ... of a CN with the gateware assist (one IFG + margin) */
#define PL_ASYNC_MTU 1514          /* largest frame a node may send in the async slot */
/* AsyncMTU (DS 301 0x1F98/8, payload bytes after the 14-byte Ethernet header): the async
 * slot is planned for one frame of 14 + mtu bytes (pl mn -m; default the Ethernet maximum);
 * a CN reports its own in IdentResponse and is refused at boot if it is larger. */
#define PL_MTU_MIN 300
#define PL_MTU_MAX (PL_ASYNC_MTU - 14)
#define PL_CN_MTU PL_MTU_MIN       /* a CN's largest async frame is its 176-byte IdentResponse */
/* The CN's async gate (pl_cn.async_guard, cores/powerlink/frames.py CN_ASYNC_GUARD_NS): a CN
 * reply may start only while it still ends this long before the next SoC. */
#define PL_CN_ASYNC_GUARD_NS (pl_wire_ns(14 + PL_CN_MTU) + 2000)
/* Async response reserve (pl mn -a, default): an invited firmware CN starts its answer this
 * long after the SoA's end (polled firmware: 46..96 us measured, bench/plnet.py); the async
 * slot holds one AsyncMTU frame or such an answer with the CN's gate guard after it. */
#define PL_ASYNC_RESPONSE_US 50

static inline uint16_t rd16(const uint8_t *p) { return p[0] | (p[1] << 8); }
static inline uint32_t rd32(const uint8_t *p)
{
	return p[0] | (p[1] << 8) | (p[2] << 16) | ((uint32_t)p[3] << 24);
}
static inline void wr16(uint8_t *p, uint16_t v) { p[0] = v; p[1] = v >> 8; }
static inline void wr32(uint8_t *p, uint32_t v)
{
	p[0] = v; p[1] = v >> 8; p[2] = v >> 16; p[3] = v >> 24;
}

const char *pl_state_name(uint8_t st);
#endif
