/* Controlled Node: NMT state machine, PRes/IdentResponse/StatusResponse, NMT commands and
 * the SDO server's async replies (sent only when the MN invites us in a SoA). */
#include <generated/csr.h>
#ifdef CSR_ETHMAC_BASE
#include <string.h>

#include "myo_regs.h"
#include "od.h"
#include "pl.h"
#include "pl_eth.h"
#include "pl_veth.h"

/* Motor objects 0..PL_HW_MOTORS-1 are MyoControl's motors 0..PL_HW_MOTORS-1 when the build has
 * MyoControl; the others (all of them without MyoControl) run the placeholder model below. */
#ifdef CSR_MYOCONTROL_BASE
#define PL_HW_MOTORS (MYO_NMOTORS < PL_MOTORS ? MYO_NMOTORS : PL_MOTORS)
#else
#define PL_HW_MOTORS 0
#endif

static uint8_t tx[PL_MAX_FRAME];   /* a PRes may carry up to 1490 payload bytes */
/* Async frames (SDO replies, virtual Ethernet answers) wait here until the MN invites us
 * (UnspecifiedInvite), one per invitation, oldest first; RS in PRes/StatusResponse tells the
 * MN how many wait. A frame that finds the queue full is dropped and counted (async_overrun):
 * the MN's SDO resend asks for it again, an IP peer retries. */
#define PL_ASYNC_QUEUE 4
#define PL_ASYNC_FRAME (14 + PL_CN_MTU)   /* the MTU this CN reports in IdentResponse */
static uint8_t async_q[PL_ASYNC_QUEUE][PL_ASYNC_FRAME];
static uint8_t async_qlen[PL_ASYNC_QUEUE];
static int async_head, async_len;   /* oldest entry, number of queued frames */

static void async_clear(void) { async_head = async_len = 0; }

static void async_push(const uint8_t *f, int n)
{
	if (async_len == PL_ASYNC_QUEUE || n > PL_ASYNC_FRAME) {
		pl.cnt.async_overrun++;
		return;
	}
	int i = (async_head + async_len++) % PL_ASYNC_QUEUE;
	memcpy(async_q[i], f, n);
	async_qlen[i] = n;
}

static void async_send_one(void)
{
	pl_eth_send(async_q[async_head], async_qlen[async_head]);
	async_head = (async_head + 1) % PL_ASYNC_QUEUE;
	async_len--;
}
/* Virtual Ethernet: an ordinary frame for us (our MAC or broadcast) -> the IPv4 host's
 * answer, if any, into the async queue (sent when the MN invites us, never in the
 * isochronous phase). Only while in the POWERLINK cycle: before PreOp1 no MN invites. */
struct veth_stats veth_cn;
static uint8_t veth_ip[4];

static void veth_rx(const uint8_t *f, int len)
{
	static uint8_t out[PL_ASYNC_FRAME];
	if (pl.nmt == ST_NOT_ACTIVE || pl.nmt == ST_BASIC_ETH || pl.nmt == ST_STOPPED)
		return;
	int n = veth_answer(f, len, pl_mac, veth_ip, out, sizeof(out), &veth_cn);
	if (!n)
		return;
	if (async_len >= PL_ASYNC_QUEUE - 1) {
		pl.cnt.async_overrun++;   /* the last entry stays free for the SDO server: a
					   * flood from the PC never crowds out the MN's SDO */
		return;
	}
	async_push(out, n);
}

/* Etherbone reads of the CN's own CSRs (LiteX's CommUDP / litex_server from the PC, through
 * the MN's bridge): that region only, word-aligned - a read elsewhere could be a memory
 * without a bus answer; writes never get here (pl_veth.c refuses them). */
#define CN_CSR_SPAN 0x10000
static int csr_read_hook(uint32_t addr, uint32_t *value)
{
	if (addr < (uint32_t)CSR_BASE || addr - (uint32_t)CSR_BASE >= CN_CSR_SPAN || (addr & 3))
		return -1;
	*value = *(volatile uint32_t *)(uintptr_t)addr;
	return 0;
}

static uint64_t last_soc;
static int32_t prev_position[PL_MOTORS];

/* DS 301 threshold counters, 0x1C0B loss of SoC and 0x1C0D loss of PReq: CumulativeCnt +1
 * and ThresholdCnt +8 per event, ThresholdCnt -1 per cycle without one; reaching Threshold
 * (0 = off, the default: see od.py) is a cycle error: the CN leaves the cycle for PreOp1, as
 * on the CN's own loss-of-SoC rule (cn_tick). 0x1C0F (CRC errors) stays 0: LiteEth drops a
 * frame with a bad FCS before the firmware sees it. */
static uint64_t soc_event_at;       /* last loss-of-SoC event (counts one per missed cycle) */
static int preq_since_soc, polled;  /* our PReq in this cycle / ever since PreOp2 */

static int threshold_event(struct od_threshold *t)
{
	t->cumulative++;
	t->count += 8;
	if (!t->threshold || t->count < t->threshold)
		return 0;
	t->count = 0;
	return 1;
}

static void threshold_ok(struct od_threshold *t)
{
	if (t->count)
		t->count--;
}

static void cycle_error(const char *what)
{
	pl_log("%s threshold reached: cycle error", what);
	sdo_server_reset();
	async_clear();
	polled = 0;
	pl_set_state(ST_PREOP1);
}

/* At each SoC in the isochronous phase: was this CN's PReq in the cycle before it? */
static void threshold_soc(void)
{
	threshold_ok(&od.loss_soc);
	if (polled && !preq_since_soc) {
		if (threshold_event(&od.loss_preq)) {
			cycle_error("loss of PReq (0x1C0D)");
			return;
		}
	} else {
		threshold_ok(&od.loss_preq);
	}
	preq_since_soc = 0;
}

/* No SoC within 0x1006 + 0x1C14 of the last one (or of the last such event): a loss of SoC. */
static void threshold_tick(uint64_t now)
{
	if (!od.cycle_len_us || !last_soc)
		return;
	uint64_t ref = last_soc > soc_event_at ? last_soc : soc_event_at;
	if (now - ref <= pl_us_to_cycles(od.cycle_len_us + od.loss_of_soc_tolerance_ns / 1000))
		return;
	soc_event_at = now;
	if (threshold_event(&od.loss_soc))
		cycle_error("loss of SoC (0x1C0B)");
}

static void reset_comm(void)
{
	polled = 0;
	sdo_server_reset();
	async_clear();
	pl_set_state(ST_RESET_COMM);
	pl_set_state(ST_NOT_ACTIVE);
}

static void reset_app(void)
{
	uint32_t basic = od.basic_eth_timeout_us;
	pl_set_state(ST_RESET_APP);
	od_init(pl.node_id);
	od.basic_eth_timeout_us = basic;   /* keep a test's setting across resets */
	memset(prev_position, 0, sizeof(prev_position));
	reset_comm();
}

void cn_start(uint8_t node_id)
{
	memset(&pl, 0, sizeof(pl));
	pl.role = PL_ROLE_CN;
	pl.node_id = node_id;
	pl.nmt = ST_OFF;
	uint8_t mac[6] = {0x02, 0x52, 0x42, 0x59, 0x00, node_id};  /* locally administered */
	pl_eth_init(mac);
	pl_eth_ignore = 1 << MT_PRES;      /* the other CNs' PRes: nothing for us in them */
	memset(&veth_cn, 0, sizeof(veth_cn));
	veth_cn_ip(node_id, veth_ip);
	pl_eth_foreign = veth_rx;
	veth_bus_read = csr_read_hook;
	pl_set_state(ST_INIT);
	od_init(node_id);
	reset_app();
}

static int rs_count(void) { return async_len; }   /* RS: 0..7 frames waiting */

#ifdef CSR_PL_CN_BASE
/* The gateware answers PReqs (cores/powerlink/assist.py CNAssist) and moves PDO data to and
 * from MyoControl itself; the firmware only keeps its PRes header bytes and its enable in
 * step with the NMT state (on from PreOp2, like the firmware PRes). */
static int assist_on(void)
{
	return pl.nmt == ST_PREOP2 || pl.nmt == ST_RTO || pl.nmt == ST_OPERATIONAL;
}

static uint32_t ctrl_w = 0xFFFFFFFF, pres_w = 0xFFFFFFFF;   /* last written */

/* The async gate (CNAssist): may a reply to the SoA go out now? Shut when the SoA was read
 * too late to answer before the next SoC (console output held the firmware up). */
static int async_open(void)
{
	return (pl_cn_status_read() >> CSR_PL_CN_STATUS_ASYNC_OPEN_OFFSET) & 1;
}

/* Is this SoA (read from LiteEth) still the last one on the wire?  A firmware held up for
 * more than a cycle reads an old SoA while the next cycle's async phase is open: its
 * invitation may be another node's slot by now. */
static int soa_current(uint8_t svid, uint8_t target)
{
	uint32_t v = pl_cn_soa_last_read();
	return (uint8_t)(v >> CSR_PL_CN_SOA_LAST_SVID_OFFSET) == svid &&
	       (uint8_t)(v >> CSR_PL_CN_SOA_LAST_TARGET_OFFSET) == target;
}

void cn_assist_off(void)
{
	pl_cn_ctrl_write(ctrl_w = 0);   /* silent at once: a stopped node must not answer */
}

static void assist_sync(void)
{
	uint32_t ctrl = (uint32_t)assist_on() << CSR_PL_CN_CTRL_ENABLE_OFFSET |
			(uint32_t)pl.node_id << CSR_PL_CN_CTRL_NODE_ID_OFFSET;
	uint32_t pres = (uint32_t)pl.nmt << CSR_PL_CN_PRES_NMT_STATUS_OFFSET |
			(uint32_t)(pl.nmt == ST_OPERATIONAL ? FL_RD : 0) << CSR_PL_CN_PRES_FLAGS_OFFSET |
			(uint32_t)(rs_count() & 7) << CSR_PL_CN_PRES_PRRS_OFFSET;
	if (pres != pres_w)
		pl_cn_pres_write(pres_w = pres);
	if (ctrl != ctrl_w)
		pl_cn_ctrl_write(ctrl_w = ctrl);
	/* after ctrl (its node_id is the filter's own MAC): the other CNs' PRes and PReqs stay
	 * out of LiteEth's RX slots, which a firmware held up by the console would find full */
	static int filter_on;
	if (!filter_on) {
		pl_cn_rx_filter_write(1u << CSR_PL_CN_RX_FILTER_PRES_OFFSET |
				      1u << CSR_PL_CN_RX_FILTER_UNICAST_OFFSET);
		filter_on = 1;
	}
}
#define PRES_BY_GATEWARE assist_on()
#else
#define PRES_BY_GATEWARE 0
static void assist_sync(void) {}
static int async_open(void) { return 1; }
static int soa_current(uint8_t svid, uint8_t target) { (void)svid; (void)target; return 1; }
void cn_assist_off(void) {}
#endif

#ifdef CSR_MYOCONTROL_BASE
/* PReq -> MyoControl motor m: setpoint<m>, then ctrl<m>.mode and .enable (deadband kept).
 * Modes 0..3 are MyoControl's (position, velocity, displacement, pwm); any other mode value
 * disables the motor (enable = 0, mode unchanged). */
static void myo_apply(int m, const struct od_motor *mo)
{
	uint32_t ctrl = MRD(CTRL, m), c;
	MWR(SETPOINT, m, (uint32_t)mo->setpoint);
	if (mo->mode <= MYOCONTROL_CTRL_MODE_PWM)
		c = PUT(PUT(ctrl, CTRL, MODE, mo->mode), CTRL, ENABLE, 1);
	else
		c = PUT(ctrl, CTRL, ENABLE, 0);
	if (c != ctrl)
		MWR(CTRL, m, c);
}

/* MyoControl motor m -> the PRes objects. status: bit 0 enabled, 1 board absent, 2 watchdog
 * safe state, 3 output saturated, 4..5 mode (bits 0 and 4..5 as in the placeholder model). */
static void myo_feedback(int m, struct od_motor *mo)
{
	uint32_t ctrl = MRD(CTRL, m), vc = MRD(VEL_CUR, m), dp = MRD(DISP_PWM, m);
	uint32_t st = MRD(STATUS, m);
	mo->position = (int32_t)MRD(POSITION, m);
	mo->velocity = (int16_t)FIELD(vc, VEL_CUR, VELOCITY);
	mo->current = (int16_t)FIELD(vc, VEL_CUR, CURRENT);
	mo->displacement = (int16_t)FIELD(dp, DISP_PWM, DISPLACEMENT);
	mo->status = FIELD(ctrl, CTRL, ENABLE) | FIELD(st, STATUS, ABSENT) << 1 |
		     FIELD(st, STATUS, SAFE) << 2 | FIELD(st, STATUS, SATURATED) << 3 |
		     FIELD(ctrl, CTRL, MODE) << 4;
}
#endif

/* A PReq's payload through the RPDO mapping (pl_pdo.c): the mapped objects get their values,
 * the others keep theirs; motors in MyoControl that got a value have it written to its
 * registers, the others run the placeholder model: feedback follows the setpoint. An entry
 * beyond a payload shorter than the mapping is not applied (counted: preq_undersized). */
static void apply_setpoints(const uint8_t *p, int size)
{
	int missing;
	uint32_t got = pdo_rx_apply(p, size, &missing);
	if (missing)
		pl.cnt.preq_undersized++;
	for (int m = 0; m < PL_MOTORS; m++) {
		struct od_motor *mo = &od.motor[m];
#ifdef CSR_MYOCONTROL_BASE
		if (m < PL_HW_MOTORS) {
			if (!PRES_BY_GATEWARE && (got >> m & 1))
				myo_apply(m, mo);   /* with the assist the gateware already did (it
						     * applies the same, default, mapping) */
			continue;
		}
#else
		(void)got;
#endif
		switch (mo->mode) {
		case 1:  mo->velocity = mo->setpoint; mo->position += mo->velocity; break;
		case 2:  mo->displacement = mo->setpoint; break;
		default: mo->position = mo->setpoint;
			 mo->velocity = mo->position - prev_position[m]; break;
		}
		prev_position[m] = mo->position;
		mo->status = 0x0001 | (mo->mode << 4);   /* bit 0: enabled */
	}
}


/* With the gateware assist the PReq setpoints reach MyoControl in gateware, which takes
 * only a PReq with the whole 12-motor payload (cores/powerlink/cn_responder.py): a shorter
 * one is applied to no motor, here neither (the OD must show what the motors got). Said
 * once per NMT state in the log; counted in preq_short. */
static void short_refused(int size)
{
	static uint64_t said;
	if (said == pl.state_since)
		return;
	said = pl.state_since;
	pl_log("PReq %d B refused: assist needs %d", size, PREQ_PAYLOAD);
}

void cn_refresh_object(uint16_t index, uint8_t sub)
{
#ifdef CSR_MYOCONTROL_BASE
	if (PRES_BY_GATEWARE && index >= 0x6100 && index <= 0x6104 && sub >= 1 &&
	    sub <= PL_HW_MOTORS)
		myo_feedback(sub - 1, &od.motor[sub - 1]);
#else
	(void)index;
	(void)sub;
#endif
}

/* The PRes payload is what the TPDO mapping says (size = the mapping's, 0x1F98/5 checked
 * when it was switched on); the frame is padded to 60 bytes. */
static void send_pres(void)
{
	memset(tx, 0, 60);
	pl_eth_header(tx, PL_MAC_PRES, MT_PRES, PL_NODE_BCAST, pl.node_id);
	tx[17] = pl.nmt;
	tx[18] = pl.nmt == ST_OPERATIONAL ? FL_RD : 0;
	tx[19] = rs_count() & 7;
	tx[20] = od.tpdo_comm.version;
#ifdef CSR_MYOCONTROL_BASE
	for (int m = 0; m < PL_HW_MOTORS; m++)
		myo_feedback(m, &od.motor[m]);   /* measured now: also what an SDO read sees */
#endif
	int n = pdo_tx_build(tx + 24);
	wr16(tx + 22, n);
	pl_eth_send(tx, 24 + n);
}

static void send_ident(void)
{
	memset(tx, 0, 176);
	pl_eth_header(tx, PL_MAC_ASND, MT_ASND, PL_NODE_BCAST, pl.node_id);   /* DS 301: to 255 */
	tx[17] = SV_IDENT;
	tx[19] = rs_count() & 7;
	tx[20] = pl.nmt;
	tx[22] = PL_EPL_VERSION;
	wr32(tx + 24, od.feature_flags);
	wr16(tx + 28, PL_CN_MTU);            /* MTU: its largest async frame fits */
	wr16(tx + 30, od.preq_limit);        /* PollInSize: 0x1F98/4 */
	wr16(tx + 32, od.pres_limit);        /* PollOutSize: 0x1F98/5 */
#ifdef CSR_PL_CN_BASE
	wr32(tx + 34, PL_CN_ASSIST_RESPONSE_NS);   /* ResponseTime: PRes from gateware */
#else
	wr32(tx + 34, PL_CN_RESPONSE_NS);          /* ResponseTime: PRes from firmware */
#endif
	wr32(tx + 40, od.device_type);
	wr32(tx + 44, od.vendor_id);
	wr32(tx + 48, od.product_code);
	wr32(tx + 52, od.revision);
	wr32(tx + 56, od.serial);
	/* IP 192.168.100.<id>/24 as DS 301 suggests for node ids; gateway .254 */
	memcpy(tx + 84, veth_ip, 4);           /* the address its virtual Ethernet answers */
	tx[88] = 255; tx[89] = 255; tx[90] = 255; tx[91] = 0;
	tx[92] = 192; tx[93] = 168; tx[94] = 100; tx[95] = 254;
	memcpy(tx + 96, "roboy-cn-", 9);
	tx[105] = '0' + pl.node_id / 100;
	tx[106] = '0' + pl.node_id / 10 % 10;
	tx[107] = '0' + pl.node_id % 10;
	pl_eth_send(tx, 176);
}

static void send_status(void)
{
	memset(tx, 0, 72);
	pl_eth_header(tx, PL_MAC_ASND, MT_ASND, PL_NODE_BCAST, pl.node_id);   /* DS 301: to 255 */
	tx[17] = SV_STATUS;
	tx[19] = rs_count() & 7;
	tx[20] = pl.nmt;
	/* 24..31 static errors (none), 32.. error history: empty (zero entries terminate) */
	pl_eth_send(tx, 72);
}

static void nmt_command(uint8_t cmd)
{
	uint8_t s = pl.nmt;
	int ok = 1;
	switch (cmd) {
	case NMT_RTO:    if (s == ST_PREOP2) pl_set_state(ST_RTO); else ok = 0; break;
	case NMT_START:  if (s == ST_RTO) pl_set_state(ST_OPERATIONAL); else ok = 0; break;
	case NMT_STOP:
		if (s == ST_PREOP2 || s == ST_RTO || s == ST_OPERATIONAL) pl_set_state(ST_STOPPED);
		else ok = 0;
		break;
	case NMT_PREOP2:
		if (s == ST_RTO || s == ST_OPERATIONAL || s == ST_STOPPED) pl_set_state(ST_PREOP2);
		else ok = 0;
		break;
	case NMT_RESET_NODE:
	case NMT_SW_RESET:   reset_app(); break;
	case NMT_RESET_COMM:
	case NMT_RESET_CONF: reset_comm(); break;
	default: ok = 0;
	}
	if (!ok) {
		pl.cnt.nmt_rejected++;
		pl_log("nmt command 0x%02x rejected in %s", cmd, pl_state_name(s));
	} else {
		pl_log("nmt command 0x%02x", cmd);
	}
}

static void on_soa(const uint8_t *f)
{
	uint8_t svid = f[20], target = f[21];
	if (target != pl.node_id)
		return;
	int raw = 0;
	if (svid != SV_NONE && pl.late_us) {           /* fault injection: `pl late` */
		uint64_t t0 = pl_now(), wait = pl_us_to_cycles(pl.late_us);
		while (pl_now() - t0 < wait)
			;
		raw = pl.late_raw;
		pl.late_us = 0;
	}
	if (svid != SV_NONE && !raw && (!async_open() || !soa_current(svid, target))) {
		/* a reply now would run into the next cycle, or this SoA is an old one: skipped,
		 * the queued SDO answer kept; the MN asks again (RS flag, its SDO resend) */
		pl.cnt.async_late++;
		return;
	}
	switch (svid) {
	case SV_IDENT:  send_ident(); break;
	case SV_STATUS: send_status(); break;
	case SV_UNSPEC:
		if (async_len && pl.nmt != ST_STOPPED)
			async_send_one();
		break;
	case SV_NONE: break;
	default: pl.cnt.bad_service++;
	}
}

static void on_asnd(const uint8_t *f, int len)
{
	uint8_t dst = f[PL_O_DST], svid = f[17];
	if (dst != pl.node_id && dst != PL_NODE_BCAST)
		return;
	if (svid == SV_NMTCMD) {
		if (pl.nmt == ST_BASIC_ETH || pl.nmt == ST_NOT_ACTIVE)
			return;   /* NMT commands only count once the node is in the POWERLINK cycle */
		nmt_command(f[18]);
	} else if (svid == SV_SDO && dst == pl.node_id) {
		int n = sdo_server(f, len, tx);
		if (n > 0)
			async_push(tx, n);
	} else if (svid < SV_IDENT || svid > SV_SDO) {
		pl.cnt.bad_service++;
	}
}

void cn_frame(const uint8_t *f, int len)
{
	uint8_t mt = f[PL_O_MTYP];
	uint8_t src = f[PL_O_SRC];
	if (mt == MT_PRES || (mt == MT_ASND && src != PL_NODE_MN && f[PL_O_DST] != pl.node_id))
		return;   /* other CNs' traffic */
	if (pl.nmt == ST_NOT_ACTIVE || pl.nmt == ST_BASIC_ETH) {
		if (mt == MT_SOA || mt == MT_SOC)
			pl_set_state(ST_PREOP1);
		else
			return;
	}
	switch (mt) {
	case MT_SOC:
		last_soc = pl_now();
		if (pl.nmt == ST_PREOP1)
			pl_set_state(ST_PREOP2);
		else if (pl.nmt == ST_PREOP2 || pl.nmt == ST_RTO || pl.nmt == ST_OPERATIONAL)
			threshold_soc();
		break;
	case MT_PREQ:
		if (f[PL_O_DST] != pl.node_id)
			return;
		if (pl.nmt == ST_PREOP2 || pl.nmt == ST_RTO || pl.nmt == ST_OPERATIONAL) {
			/* setpoints only from a PReq the MN marks valid (RD), else keep the last
			 * ones: the safe state for a not-ready frame (a truncated one, its size
			 * beyond the frame, never gets here: pl_check_frame). The payload goes
			 * through the RPDO mapping; shorter than the 12-motor layout is counted
			 * preq_short (valid if the mapping fits), shorter than the mapping
			 * preq_undersized (an error: only the entries inside are applied). A PDO
			 * version whose main part differs from 0x1400/2 is not applied. */
			preq_since_soc = polled = 1;
			if (pl.nmt == ST_OPERATIONAL && (f[18] & FL_RD)) {
				int size = rd16(f + 22);
				if (size < PREQ_PAYLOAD)
					pl.cnt.preq_short++;
				if ((f[20] ^ od.rpdo_comm.version) & 0xF0)
					pl.cnt.pdo_version++;
				else if (!PRES_BY_GATEWARE || size >= pdo_rx_bytes())
					apply_setpoints(f + 24, size);
				else
					short_refused(size);
			}
			/* with the gateware PRes nothing to do here: the motor objects are read
			 * from MyoControl when an SDO read asks (cn_refresh_object); reading all
			 * 12 motors' registers here cost more per PReq than a short cycle has */
			if (pl.fault_mute)
				pl.fault_mute--;
			else if (!PRES_BY_GATEWARE)
				send_pres();
			if (pl.fault_fallback && pl.nmt == ST_RTO) {
				pl.fault_fallback = 0;
				pl_log("fault: comm reset in READY_TO_OPERATE");
				reset_comm();
			}
		}
		break;
	case MT_SOA:
		on_soa(f);
		break;
	case MT_ASND:
		on_asnd(f, len);
		break;
	}
}

void cn_tick(void)
{
	od.nmt_state = pl.nmt;
	assist_sync();
	uint64_t now = pl_now();
	if (pl.nmt == ST_NOT_ACTIVE &&
	    now - pl.state_since > pl_us_to_cycles(od.basic_eth_timeout_us)) {
		pl_set_state(ST_BASIC_ETH);
		return;
	}
	if (pl.nmt == ST_PREOP2 || pl.nmt == ST_RTO || pl.nmt == ST_OPERATIONAL) {
		threshold_tick(now);
		if (pl.nmt == ST_PREOP1)
			return;
		/* loss of SoC: 0x1C14 if set, else 8 cycles (0x1006), else 1 s before configuration */
		uint32_t tol_us = od.loss_of_soc_tolerance_ns ? od.loss_of_soc_tolerance_ns / 1000 :
				  od.cycle_len_us ? 8 * od.cycle_len_us : 1000000;
		uint64_t ref = last_soc > pl.state_since ? last_soc : pl.state_since;
		if (now - ref > pl_us_to_cycles(tol_us)) {
			pl.cnt.soc_lost++;
			pl_log("loss of SoC (> %u us)", (unsigned)tol_us);
			polled = 0;
			sdo_server_reset();
			async_clear();
			pl_set_state(ST_PREOP1);
		}
	}
}
#endif
