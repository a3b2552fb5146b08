/* POWERLINK node: common state, counters, event log and the polled main loop hook. */
#ifndef PL_H
#define PL_H
#include <stdint.h>
#include "pl_defs.h"

enum pl_role { PL_ROLE_NONE, PL_ROLE_CN, PL_ROLE_MN };

/* Rejections are counted here (never a crash): `pl status` prints them. */
struct pl_counters {
	uint32_t rx_pl;          /* POWERLINK frames addressed to us */
	uint32_t oversized;      /* longer than 1514 bytes */
	uint32_t truncated;      /* shorter than its message type / size field needs */
	uint32_t preq_short;     /* CN: valid PReq mapping fewer than the 12 motors (applied to
				  * the motors it covers) */
	uint32_t preq_undersized; /* CN: PReq payload shorter than its RPDO mapping (an error: the
				  * entries inside it applied, the others keep their values) */
	uint32_t pdo_version;    /* CN: PReq PDO version (main part) != 0x1400/2: not applied */
	uint32_t bad_mtyp;       /* unknown MessageType */
	uint32_t bad_service;    /* unknown ASnd ServiceID / SoA service */
	uint32_t nmt_rejected;   /* NMT command not allowed in the current state / unknown */
	uint32_t sdo_aborts;     /* SDO requests answered with an abort */
	uint32_t sdo_seq_errors; /* SDO frames outside a valid connection */
	uint32_t sdo_resent;     /* SDO frames sent again (client: unanswered; server: asked again) */
	uint32_t sdo_duplicates; /* SDO answers received twice (after a resend), ignored */
	uint32_t sdo_acks;       /* server: bare sequence-layer acks (no command): not answered */
	uint32_t soc_lost;       /* CN: loss of SoC -> PreOp1 */
	uint32_t async_overrun;  /* CN: async frame dropped, the queue (PL_ASYNC_QUEUE) was full */
	uint32_t async_late;     /* CN: invited, but the async gate was already shut (the SoA
				  * was read too late): not sent, the MN invites again */
	uint32_t injected_drops; /* frames dropped on purpose by `pl drop` (loss tests) */
};

struct pl_node {
	enum pl_role role;
	uint8_t node_id;
	uint8_t nmt;             /* own NMT state, wire code */
	uint64_t state_since;    /* sys cycles */
	struct pl_counters cnt;
	uint32_t drop_sdo;       /* fault injection: drop this many received SDO frames */
	uint32_t late_us;        /* fault injection (CN): answer the next SoA invitation this
				  * late, as a firmware held up by the console would */
	uint8_t late_raw;        /* ... and send without the firmware's gate check */
	uint8_t fault_fallback;  /* fault injection (CN, `pl fault fallback`): answer the first
				  * PReq in READY_TO_OPERATE, then reset the communication, as an
				  * openPOWERLINK CN does on a PReq beyond its 0x1F98/4 limit */
	uint32_t fault_mute;     /* fault injection (CN, `pl fault mute <n>`): answer none of the
				  * next n PReqs, staying in its NMT state: the MN loses a CN that
				  * never noticed it was lost */
};
extern struct pl_node pl;

void pl_poll(void);                 /* run from the main loop between shell polls */
void pl_set_state(uint8_t st);      /* logs the transition */
void pl_log(const char *fmt, ...);  /* event log ring, shown by `pl log` */
void pl_log_dump(void);
uint64_t pl_now(void);              /* sys cycles */
/* Wire time of a frame of len bytes (without FCS; padded to 60) at 100 Mbit/s, preamble, FCS
 * and inter-frame gap included; the async slot (one frame of 14 + mtu bytes or, if longer, a
 * CN answer async_response_ns after the SoA plus the CN's gate guard); and the shortest cycle
 * that fits ncns CNs (SoC, PReq + response_ns + PRes per CN, SoA, the async slot). */
uint32_t pl_wire_ns(int len);
uint32_t pl_async_slot_ns(uint32_t mtu, uint32_t async_response_ns);
uint32_t pl_min_cycle_ns(int ncns, uint32_t response_ns, uint32_t mtu, uint32_t async_response_ns);
uint64_t pl_us_to_cycles(uint32_t us);
uint32_t pl_cycles_to_us(uint64_t c);
/* Checks the length a message type needs; returns 0 if the frame is acceptable. */
int pl_check_frame(const uint8_t *f, int len);

/* CN (pl_cn.c) */
void cn_start(uint8_t node_id);
void cn_assist_off(void);           /* CN: stop the gateware PRes auto-response now */
void cn_frame(const uint8_t *f, int len);
void cn_tick(void);
/* CN: before an object of the dictionary is read (SDO, console): fetch MyoControl's feedback
 * into a motor object (0x6100..0x6104) when the gateware builds the PRes */
void cn_refresh_object(uint16_t index, uint8_t sub);

/* MN (pl_mn.c) */
int mn_start(uint32_t cycle_us, const uint8_t *cns, int ncns, uint32_t response_ns,
	     uint32_t mtu, uint32_t async_response_us);
void mn_frame(const uint8_t *f, int len);
void mn_tick(void);

/* SDO server (pl_sdo.c): handles an ASnd SDO frame, builds the reply in out (or returns 0). */
int sdo_server(const uint8_t *f, int len, uint8_t *out);
void sdo_server_reset(void);
#endif
