/* Managing Node: per-CN boot state and cycle statistics (shown by the `pl` commands). */
#ifndef PL_MN_H
#define PL_MN_H
#include <stdint.h>
#include "pl_defs.h"

#define MN_MAX_CNS 8

enum cn_step { CN_IDENT, CN_STATUS, CN_SDO, CN_ENABLE_RTO, CN_START, CN_OPERATIONAL,
	       CN_REFUSED };

struct mn_cn {
	uint8_t id, step, nmt, in_iso, mac[6];
	uint8_t preq_motors;                 /* motors its PReq payload maps (pl preq; 12) */
	uint16_t preq_bytes;                 /* PReq payload size (pl preq ... [bytes]): the
	                                      * motors, zero-padded to this; 0 = 5 x motors */
	uint16_t thr;                        /* loss threshold counter (+8 miss, -1 ok) */
	uint16_t cfg_k;                      /* step sdo: next transfer of its configuration
	                                      * (pl_cdc.c cdc_transfer) */
	uint32_t boots, losses, pres_ok, pres_miss, step_cycle;
	uint32_t retries;                    /* boot steps that failed (timeout, abort): booted again */
	uint32_t fallbacks;                  /* reported a lower NMT state than its boot step needs */
	uint8_t invited;                     /* service of the last SoA that invited it (0 none) */
	uint8_t reset_pending;               /* identified beyond PRE_OPERATIONAL_2: reset it first */
	uint8_t rs;                          /* RS of its last PRes / Ident- / StatusResponse:
	                                      * async frames waiting in it (0..7, DS 301) */
	uint32_t rs_invites;                 /* UnspecifiedInvites sent for its RS */
	uint32_t invited_cycle;              /* ... planned in that cycle (mn.st.cycles) */
	uint32_t response_ns;                /* its IdentResponse ResponseTime */
	uint16_t mtu;                        /* its IdentResponse MTU */
	uint32_t lat_min_us, lat_max_us;
	uint32_t lat_clk, lat_max_clk;       /* gateware engine: PReq end -> PRes start, clocks */
	uint64_t lat_sum_us;
	int32_t setpoint[PL_MOTORS];
	uint8_t mode[PL_MOTORS];
	uint8_t pres[PRES_PAYLOAD];          /* last PRes payload */
	/* SDO client */
	uint8_t sdo_state, sdo_snr, sdo_peer_snr, sdo_tid, sdo_cmd, sdo_sub, sdo_sent;
	uint8_t sdo_ack;                     /* an answer came: acknowledge it (bare ack frame) */
	uint16_t sdo_index;
	uint64_t sdo_value;                  /* up to 8 bytes: a PDO mapping entry is a u64 */
	uint32_t sdo_result, sdo_wait, sdo_resent;
	int sdo_size;
	uint8_t sdo_last[SDO_O_DATA + 4 + 8]; /* last client frame (an 8-byte write at most),
	                                      * resent when its answer is lost */
	uint8_t sdo_last_len;
};

struct mn_stats {
	uint32_t cycles, periods, overruns, late_pres, unexpected, async_late;
	uint32_t uninvited;                  /* Ident/StatusResponse to 255 from a node not invited */
	uint32_t console_missed;             /* cycles not followed while the console printed */
	uint32_t veth_slots;                 /* async slots the MN took for a PC frame */
	uint32_t period_min_us, period_max_us, busy_max_us;
	uint64_t period_sum_us;
	uint64_t last_soc, boot_start, boot_done;
};

struct mn {
	uint32_t cycle_us, pres_timeout_us, threshold;
	uint32_t response_ns;                /* PReq -> PRes the cycle was planned with */
	uint32_t mtu;                        /* AsyncMTU the async slot was planned with */
	uint32_t async_response_us;          /* ... and the CNs' async response reserve */
	int hw_soc;                          /* 1: the gateware runs the isochronous phase */
	int ncns;
	struct mn_cn cn[MN_MAX_CNS];
	struct mn_stats st;
};
extern struct mn mn;

struct mn_cn *mn_find(uint8_t id);
/* Boot step supervision: a step that does not finish in this many MN cycles failed (its
 * reason is logged) and the CN is booted again from IdentRequest. CN_SDO has its own limit
 * (the client's SDO_WAIT_CYCLES invitations per transfer). */
#define MN_STEP_TIMEOUT_CYCLES 400
/* An answer to an invitation (IdentResponse / StatusResponse to 255) is taken from the
 * invited node only, this many cycles after the SoA at most (its firmware may be slow). */
#define MN_INVITE_CYCLES 4
const char *mn_step_name(int step);

/* Starts an SDO transfer to a CN for a caller outside the boot (console `pl sdo`, the host
 * port's SDO gateway; the client runs in the async slots): 0, or why not (enum below). The
 * result lands in cn->sdo_result (0 done, abort code, or 0xFFFFFFFF timeout) when
 * mn_sdo_busy() is 0 again. A CN in its boot configuration is refused: that step owns the
 * client (each result is taken as the configuration's next transfer). */
enum { MN_SDO_RUNNING = -1, MN_SDO_OFFLINE = -2, MN_SDO_CONFIGURING = -3 };
int mn_sdo_start(struct mn_cn *c, int write, uint16_t index, uint8_t sub, uint64_t value,
		 int size);
int mn_sdo_busy(const struct mn_cn *c);
void mn_iso_feedback(int i);            /* gateware engine: slot i's PRes payload -> pres */
#endif
