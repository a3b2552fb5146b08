/* Managing Node: boots the configured CNs (IdentRequest -> StatusRequest until PreOp2 ->
 * SDO write of 0x1006 -> EnableReadyToOperate -> StartNode), runs SoC / PReq-PRes per CN /
 * SoA cycles paced by LiteX's timer0, detects lost CNs with threshold counters and re-boots
 * them when they answer again. One async frame per cycle (SoA invite or the MN's own ASnd).
 * Every boot step is supervised: a step that times out or fails, and a CN whose PRes /
 * StatusResponse shows a lower NMT state than its step needs (it fell back), is logged,
 * counted and booted again from IdentRequest. */
#include <generated/csr.h>
#ifdef CSR_ETHMAC_BASE
#include <stdio.h>
#include <string.h>
#include <generated/soc.h>

#include "pl.h"
#include "pl_cdc.h"
#include "pl_eth.h"
#include "pl_mn.h"
#include "pl_veth.h"
#include "shell.h"

struct mn mn;
static uint8_t tx[200];
#ifdef CSR_PL_ISO_BASE
static void iso_stop(void);
#endif
static unsigned int rr;               /* round-robin start for the async slot */
static struct mn_cn *awaiting;        /* CN whose PRes we wait for (inside a cycle) */
static unsigned int mn_shell_seen;     /* shell_activity at the last cycle the MN followed */

/* n cycles not followed: the console's fault if the shell moved since the last cycle (a
 * command's output blocks on the UART: ~35 ms for `pl stats` at 115200 baud), the
 * firmware's own otherwise. Called once per cycle the MN looks at (n may be 0). */
static void cycles_missed(uint32_t n)
{
	if (shell_activity != mn_shell_seen)
		mn.st.console_missed += n;
	else
		mn.st.overruns += n;
	mn_shell_seen = shell_activity;
}

enum { SDO_IDLE, SDO_INIT_SENT, SDO_INITRESP_SENT, SDO_READY, SDO_CMD_SENT };
/* Generous: in the multi-process sim each node has its own simulated clock, and a CN starved
 * of CPU answers late in MN time (a real network answers within one cycle). */
#define SDO_WAIT_CYCLES 200
/* No answer after this many invitations: the request or the answer was lost (a full RX slot,
 * a burst); resend the same frame (same sequence number, so the server answers it again). */
#define SDO_RETRY_CYCLES 16

struct mn_cn *mn_find(uint8_t id)
{
	for (int i = 0; i < mn.ncns; i++)
		if (mn.cn[i].id == id)
			return &mn.cn[i];
	return 0;
}

static void set_step(struct mn_cn *c, int step)
{
	c->step = step;
	c->step_cycle = mn.st.cycles;
}

const char *mn_step_name(int step)
{
	static const char *names[] = {"ident", "status", "sdo", "enable_rto", "start",
				      "operational", "refused"};
	return step >= 0 && step <= CN_REFUSED ? names[step] : "?";
}

static void cn_reset(struct mn_cn *c)
{
	c->in_iso = 0;
	c->thr = 0;
	c->nmt = 0;
	c->sdo_state = SDO_IDLE;
	c->sdo_sent = 0;
	c->sdo_cmd = 0;
	c->sdo_ack = 0;
	c->invited = 0;
	c->reset_pending = 0;
	c->rs = 0;
	set_step(c, CN_IDENT);
}

/* The CN is booted again from IdentRequest (log lines are short: LOG_LEN in pl.c). */
static void boot_again(struct mn_cn *c)
{
	c->retries++;
	pl_log("CN %u booted again: retry %u, cycle %u", c->id, (unsigned)c->retries,
	       (unsigned)mn.st.cycles);
	cn_reset(c);
}

/* A boot step failed: which and why (why: a format with up to two numbers) logged, counted,
 * the CN booted again. */
static void boot_failed(struct mn_cn *c, const char *why, unsigned a, unsigned b)
{
	char w[64];
	snprintf(w, sizeof(w), why, a, b);
	pl_log("CN %u %s failed: %s", c->id, mn_step_name(c->step), w);
	boot_again(c);
}

/* NMT states in boot order (0: not in the POWERLINK cycle, STOPPED included). */
static int nmt_rank(uint8_t st)
{
	switch (st) {
	case ST_PREOP1: return 1;
	case ST_PREOP2: return 2;
	case ST_RTO: return 3;
	case ST_OPERATIONAL: return 4;
	default: return 0;
	}
}

/* The lowest state a CN may report at each boot step (after StatusResponse showed PreOp2). */
static int step_needs(int step)
{
	switch (step) {
	case CN_SDO: case CN_ENABLE_RTO: return 2;
	case CN_START: return 3;
	default: return 0;
	}
}

/* c reported nmt: a CN below what its boot step needs fell back (e.g. it reset its
 * communication): counted, logged and booted again. Returns 1 if so. */
static int fell_back(struct mn_cn *c, uint8_t nmt)
{
	if (nmt_rank(nmt) >= step_needs(c->step))
		return 0;
	c->fallbacks++;
	pl_log("CN %u fell back to %s", c->id, pl_state_name(nmt));
	pl_log("CN %u fell back at step %s", c->id, mn_step_name(c->step));
	boot_again(c);
	return 1;
}

int mn_start(uint32_t cycle_us, const uint8_t *cns, int ncns, uint32_t response_ns,
	     uint32_t mtu, uint32_t async_response_us)
{
	memset(&pl, 0, sizeof(pl));
	memset(&mn, 0, sizeof(mn));
	pl.role = PL_ROLE_MN;
	pl.node_id = PL_NODE_MN;
	uint8_t mac[6] = {0x02, 0x52, 0x42, 0x59, 0x00, PL_NODE_MN};
	pl_eth_init(mac);
	pl_eth_ignore = 0;
#ifdef CSR_HOSTETHMAC_BASE
	/* the virtual Ethernet bridge: the CNs' ordinary frames go to the PC's MAC, not ours */
	pl_eth_foreign = veth_mn_from_segment;
	pl_eth_promisc = 1;
#endif
	mn.cycle_us = cycle_us;
	mn.response_ns = response_ns;
	mn.mtu = mtu;
	mn.async_response_us = async_response_us;
	mn.pres_timeout_us = cycle_us / 2 / (ncns ? ncns : 1);
	mn.threshold = 24;                 /* three consecutive misses */
	mn.ncns = ncns;
	for (int i = 0; i < ncns; i++) {
		const struct cdc_node *cfg = cdc_node(cns[i]);
		mn.cn[i].id = cns[i];
		mn.cn[i].preq_motors = PL_MOTORS;
		if (cfg && cfg->preq_limit) {
			/* its PReq is as long as the .cdc's 0x1F8B says (the CN's RPDO mapping
			 * expects that size): the setpoints in the default layout, cut or padded */
			mn.cn[i].preq_bytes = cfg->preq_limit;
			mn.cn[i].preq_motors = cfg->preq_limit / PREQ_MOTOR_BYTES < PL_MOTORS ?
					       cfg->preq_limit / PREQ_MOTOR_BYTES : PL_MOTORS;
		}
		cn_reset(&mn.cn[i]);
	}
	mn.st.period_min_us = 0xFFFFFFFF;
	mn.st.boot_start = pl_now();
	pl_set_state(ST_INIT);
	pl_set_state(ST_NOT_ACTIVE);
	pl_set_state(ST_PREOP1);
	/* timer0 in periodic mode: its zero event starts each cycle */
	timer0_en_write(0);
	timer0_load_write(pl_us_to_cycles(cycle_us));
	timer0_reload_write(pl_us_to_cycles(cycle_us));
	timer0_ev_pending_write(1);
	timer0_en_write(1);
#ifdef CSR_PL_ISO_BASE
	/* the gateware cycle starts with the isochronous phase (PreOp2), see mn_tick */
	iso_stop();
	pl_iso_cycle_ticks_write(pl_us_to_cycles(cycle_us));
	/* PRes timeout from the PReq's end: the planned response beyond one IFG + the PRes */
	uint32_t tmo = (response_ns + pl_wire_ns(24 + PRES_PAYLOAD)) / 20 + 250;
	pl_iso_pres_timeout_ticks_write(tmo > 0xFFFF ? 0xFFFF : tmo);
	pl_iso_threshold_write(mn.threshold);
#endif
	return 0;
}

int mn_sdo_busy(const struct mn_cn *c) { return c->sdo_cmd != 0; }

/* The client's next transfer (its caller made sure none is running). */
static void sdo_begin(struct mn_cn *c, int write, uint16_t index, uint8_t sub, uint64_t value,
		      int size)
{
	c->sdo_cmd = write ? SDO_WRITE_BY_INDEX : SDO_READ_BY_INDEX;
	c->sdo_index = index;
	c->sdo_sub = sub;
	c->sdo_value = value;
	c->sdo_size = size;
	c->sdo_wait = 0;
}

int mn_sdo_start(struct mn_cn *c, int write, uint16_t index, uint8_t sub, uint64_t value,
		 int size)
{
	if (!c->in_iso)
		return MN_SDO_OFFLINE;
	if (c->step == CN_SDO)
		return MN_SDO_CONFIGURING;
	if (c->sdo_cmd)
		return MN_SDO_RUNNING;
	sdo_begin(c, write, index, sub, value, size);
	return 0;
}

static void sdo_done(struct mn_cn *c, uint32_t result)
{
	c->sdo_result = result;
	c->sdo_cmd = 0;
	if (result == 0xFFFFFFFF) {
		pl_log("sdo to CN %u timed out", c->id);
		c->sdo_state = SDO_IDLE;
	}
	if (c->step != CN_SDO)
		return;
	/* the boot's configuration (pl_cdc.c): 0x1006, or the .cdc's entries and the verify
	 * reads of 0x1020; any abort, timeout or mismatch fails the step */
	struct cdc_xfer x;
	char why[48];
	if (result) {
		snprintf(why, sizeof(why), result == 0xFFFFFFFF ? "SDO 0x%04x/%u timeout" :
			 "SDO 0x%04x/%u abort 0x%08x", c->sdo_index, c->sdo_sub, (unsigned)result);
		boot_failed(c, why, 0, 0);
	} else if (cdc_transfer(c->id, mn.cycle_us, c->cfg_k, &x) && x.verify &&
		   (uint32_t)c->sdo_value != x.expect) {
		snprintf(why, sizeof(why), "0x1020/%u = %u, the .cdc expects %u", x.sub,
			 (unsigned)c->sdo_value, (unsigned)x.expect);
		boot_failed(c, why, 0, 0);
	} else {
		c->cfg_k++;
	}
}

/* Builds the client's next SDO frame for the MN's async slot, or returns 0. */
static int sdo_client_frame(struct mn_cn *c)
{
	uint8_t scon = CON_VALID, rcon = CON_VALID;
	int n = 22;
	memset(tx, 0, 60);
	pl_eth_header(tx, PL_MAC_ASND, MT_ASND, c->id, PL_NODE_MN);
	tx[17] = SV_SDO;
	switch (c->sdo_state) {
	case SDO_IDLE:
		c->sdo_snr = (c->sdo_snr + 1) & 0x3F;
		scon = CON_INIT;
		rcon = CON_NONE;
		c->sdo_state = SDO_INIT_SENT;
		break;
	case SDO_INIT_SENT:
		c->sdo_snr = (c->sdo_snr + 1) & 0x3F;
		rcon = CON_INIT;
		c->sdo_state = SDO_INITRESP_SENT;
		break;
	case SDO_READY:
		c->sdo_snr = (c->sdo_snr + 1) & 0x3F;
		c->sdo_ack = 0;               /* this frame acknowledges the last answer, too */
		tx[SDO_O_TID] = ++c->sdo_tid;
		tx[SDO_O_CMD] = c->sdo_cmd;
		wr16(tx + SDO_O_DATA, c->sdo_index);
		tx[SDO_O_DATA + 2] = c->sdo_sub;
		n = SDO_O_DATA + 4;
		if (c->sdo_cmd == SDO_WRITE_BY_INDEX) {
			for (int i = 0; i < c->sdo_size; i++)
				tx[n++] = c->sdo_value >> (8 * i);
		}
		wr16(tx + SDO_O_SEGSZ, n - SDO_O_DATA);
		c->sdo_state = SDO_CMD_SENT;
		break;
	default:
		return 0;
	}
	tx[SDO_O_RSEQ] = (c->sdo_peer_snr << 2) | rcon;
	tx[SDO_O_SSEQ] = (c->sdo_snr << 2) | scon;
	c->sdo_sent = 1;
	memcpy(c->sdo_last, tx, n);
	c->sdo_last_len = n;
	return n;
}

/* A bare sequence-layer acknowledgement of the server's last frame (no command layer, the
 * send sequence number unchanged), as a DS 301 client sends it when it has no request. */
static int sdo_ack_frame(struct mn_cn *c)
{
	memset(tx, 0, 60);
	pl_eth_header(tx, PL_MAC_ASND, MT_ASND, c->id, PL_NODE_MN);
	tx[17] = SV_SDO;
	tx[SDO_O_RSEQ] = (c->sdo_peer_snr << 2) | CON_VALID;
	tx[SDO_O_SSEQ] = (c->sdo_snr << 2) | CON_VALID;
	c->sdo_ack = 0;
	return 22;
}

static void sdo_client_rx(struct mn_cn *c, const uint8_t *f, int len)
{
	uint8_t rcon = f[SDO_O_RSEQ] & 3, scon = f[SDO_O_SSEQ] & 3;
	if ((f[SDO_O_RSEQ] >> 2) != c->sdo_snr) {
		/* it acknowledges an older frame of ours: a stale answer (e.g. to a frame we
		 * resent, still queued at the CN), not the answer to the last one */
		pl.cnt.sdo_duplicates++;
		return;
	}
	if ((c->sdo_state == SDO_READY || c->sdo_state == SDO_CMD_SENT) && scon == CON_VALID &&
	    (f[SDO_O_SSEQ] >> 2) == c->sdo_peer_snr) {
		pl.cnt.sdo_duplicates++;      /* second answer to a resent request: already handled */
		return;
	}
	c->sdo_peer_snr = f[SDO_O_SSEQ] >> 2;
	c->sdo_sent = 0;
	c->sdo_wait = 0;
	if (c->sdo_state == SDO_INIT_SENT && rcon == CON_INIT && scon == CON_INIT)
		return;                       /* InitAck: next async slot sends InitResp */
	if (c->sdo_state == SDO_INITRESP_SENT && scon == CON_VALID) {
		c->sdo_state = SDO_READY;
		return;
	}
	if (c->sdo_state == SDO_CMD_SENT && scon == CON_VALID && len >= SDO_O_DATA &&
	    (f[SDO_O_FLAGS] & SDO_FL_RESPONSE) && f[SDO_O_TID] == c->sdo_tid) {
		c->sdo_state = SDO_READY;
		c->sdo_ack = 1;
		if (f[SDO_O_FLAGS] & SDO_FL_ABORT) {
			sdo_done(c, rd32(f + SDO_O_DATA));
		} else {
			uint16_t seg = rd16(f + SDO_O_SEGSZ);
			uint64_t v = 0;
			for (int i = 0; i < seg && i < 8 && SDO_O_DATA + i < len; i++)
				v |= (uint64_t)f[SDO_O_DATA + i] << (8 * i);
			c->sdo_value = v;
			c->sdo_size = seg;
			sdo_done(c, 0);
		}
		return;
	}
	/* anything else (connection refused, unexpected state): restart the connection */
	pl.cnt.sdo_seq_errors++;
	c->sdo_state = SDO_IDLE;
}

static void send_nmt(struct mn_cn *c, uint8_t cmd)
{
	memset(tx, 0, 60);
	pl_eth_header(tx, PL_MAC_ASND, MT_ASND, c->id, PL_NODE_MN);
	tx[17] = SV_NMTCMD;
	tx[18] = cmd;
	pl_eth_send(tx, 60);
	pl_log("CN %u: nmt command 0x%02x", c->id, cmd);
}

/* What the MN does with the async slot for CN c: invite (svid) or its own frame (own=1). */
static int async_for(struct mn_cn *c, uint8_t *svid, int *own)
{
	*own = 0;
	switch (c->step) {
	case CN_IDENT:
		if (c->reset_pending) {       /* NMTResetCommunication before it is identified again */
			c->reset_pending = 0;
			*own = NMT_RESET_COMM;
			return 1;
		}
		*svid = SV_IDENT;
		return 1;
	case CN_STATUS: *svid = SV_STATUS; return 1;
	case CN_ENABLE_RTO:
		if (c->nmt == ST_PREOP2) { *own = NMT_RTO; return 1; }
		return 0;
	case CN_START:
		if (c->nmt == ST_RTO) { *own = NMT_START; return 1; }
		return 0;
	}
	if (c->sdo_cmd && c->in_iso) {
		if (c->sdo_sent) {            /* reply pending: invite the CN to send it */
			if (++c->sdo_wait > SDO_WAIT_CYCLES) {
				sdo_done(c, 0xFFFFFFFF);
				return 0;
			}
			if (c->sdo_wait % SDO_RETRY_CYCLES == 0) {
				*own = -2;            /* resend the unanswered frame */
				return 1;
			}
			*svid = SV_UNSPEC;
			return 1;
		}
		*own = -1;                    /* next client frame */
		return 1;
	}
	if (c->sdo_ack && c->in_iso && c->sdo_state == SDO_READY) {
		*own = -3;                    /* acknowledge the last answer */
		return 1;
	}
	/* DS 301: a CN with frames waiting (RS > 0: its SDO server's or its virtual Ethernet's)
	 * sends one when an UnspecifiedInvite names it. The RS of the PRes right after an
	 * invitation may be older than the CN's answer to it: not taken for another one. */
	if (c->rs && c->in_iso &&
	    !(c->invited == SV_UNSPEC && mn.st.cycles - c->invited_cycle < 2)) {
		c->rs_invites++;
		*svid = SV_UNSPEC;
		return 1;
	}
	return 0;
}

/* The async slot of one cycle: whom the SoA invites (svid/target), or the MN itself (own:
 * > 0 an NMT command, -1 the next SDO client frame, -2 a resend, -3 an SDO ack). Planned before the SoA
 * goes out, the MN's own frame is sent right after it (send_own). */
static struct {
	struct mn_cn *sel;
	int own;
	uint8_t svid, target;
} plan;

#define OWN_VETH -4                   /* plan.own: the MN sends a PC frame (pl_veth.h) */

static void plan_async(void)
{
	uint8_t svid = SV_NONE, target = 0;
	int own = 0;
	struct mn_cn *sel = 0;
	/* a PC frame (host port builds) takes every other slot while the CNs need them, any free
	 * one otherwise: the boot, SDO and the CNs' answers keep half of the slots under a flood
	 * from the PC */
	int veth = 0, veth_first = 0;
#ifdef CSR_HOSTETHMAC_BASE
	static int veth_last;
	veth = veth_mn_ready();
	veth_first = veth && !veth_last;
	veth_last = 0;
#endif
	if (!veth_first) {
		for (int k = 0; k < mn.ncns && !sel; k++) {
			struct mn_cn *c = &mn.cn[(rr + k) % mn.ncns];
			struct cdc_xfer x;
			if (c->step == CN_SDO && !c->sdo_cmd &&
			    cdc_transfer(c->id, mn.cycle_us, c->cfg_k, &x))
				/* boot step: its configuration, one transfer after the other */
				sdo_begin(c, x.write, x.index, x.sub, x.value, x.size);
			if (async_for(c, &svid, &own))
				sel = c;
		}
		rr++;
	}
	if (sel && !own) {
		target = sel->id;
		sel->invited = svid;          /* its answer to 255 is taken from it alone */
		sel->invited_cycle = mn.st.cycles;
	}
	if (sel && own) {
		svid = SV_UNSPEC;             /* the MN invites itself */
		target = PL_NODE_MN;
	}
	if (!sel && veth) {
#ifdef CSR_HOSTETHMAC_BASE
		veth_last = 1;
#endif
		mn.st.veth_slots++;
		own = OWN_VETH;
		svid = SV_UNSPEC;             /* the MN invites itself */
		target = PL_NODE_MN;
	}
	plan.sel = sel;
	plan.own = own;
	plan.svid = svid;
	plan.target = target;
}

static void send_own(void)
{
	struct mn_cn *sel = plan.sel;
#ifdef CSR_HOSTETHMAC_BASE
	if (plan.own == OWN_VETH) {
		veth_mn_send();
		plan.own = 0;
		return;
	}
#endif
	if (sel && plan.own > 0) {
		send_nmt(sel, plan.own);
	} else if (sel && plan.own == -2) {
		sel->sdo_resent++;
		pl.cnt.sdo_resent++;
		memcpy(tx, sel->sdo_last, sel->sdo_last_len);
		pl_eth_send(tx, sel->sdo_last_len);
	} else if (sel && plan.own == -3) {
		pl_eth_send(tx, sdo_ack_frame(sel));
	} else if (sel && plan.own < 0) {
		int n = sdo_client_frame(sel);
		if (n)
			pl_eth_send(tx, n);
	}
	plan.sel = 0;
}

static void send_soa(void)
{
	plan_async();
	memset(tx, 0, 60);
	pl_eth_header(tx, PL_MAC_SOA, MT_SOA, PL_NODE_BCAST, PL_NODE_MN);
	tx[17] = pl.nmt;
	tx[20] = plan.svid;
	tx[21] = plan.target;
	tx[22] = PL_EPL_VERSION;
	pl_eth_send(tx, 60);
	send_own();
}

static void send_soc(void)
{
	uint64_t now = pl_now();
	uint64_t us = pl_cycles_to_us(now);
	memset(tx, 0, 60);
	pl_eth_header(tx, PL_MAC_SOC, MT_SOC, PL_NODE_BCAST, PL_NODE_MN);
	tx[18] = 0;
	wr32(tx + 20, us / 1000000);                 /* NetTime: MN uptime */
	wr32(tx + 24, (us % 1000000) * 1000);
	wr32(tx + 28, (uint32_t)us);                 /* RelativeTime, us */
	wr32(tx + 32, (uint32_t)(us >> 32));
	pl_eth_send(tx, 60);
	if (mn.st.last_soc) {
		uint32_t p = pl_cycles_to_us(now - mn.st.last_soc);
		if (p < mn.st.period_min_us) mn.st.period_min_us = p;
		if (p > mn.st.period_max_us) mn.st.period_max_us = p;
		mn.st.period_sum_us += p;
		mn.st.periods++;
	}
	mn.st.last_soc = now;
}

static void send_preq(struct mn_cn *c)
{
	int size = c->preq_motors * PREQ_MOTOR_BYTES;   /* payload: the first preq_motors */
	if (c->preq_bytes > size)
		size = c->preq_bytes;                   /* zero-padded (pl preq ... [bytes]) */
	memset(tx, 0, 24 + size);
	pl_eth_header(tx, c->mac, MT_PREQ, c->id, PL_NODE_MN);
	tx[18] = pl.nmt == ST_OPERATIONAL && c->step == CN_OPERATIONAL ? FL_RD : 0;
	wr16(tx + 22, size);
	for (int m = 0; m < c->preq_motors; m++) {
		wr32(tx + 24 + m * PREQ_MOTOR_BYTES, c->setpoint[m]);
		tx[24 + m * PREQ_MOTOR_BYTES + 4] = c->mode[m];
	}
	pl_eth_send(tx, 24 + size);              /* padded to 60 bytes */
}

static void lost(struct mn_cn *c, const char *why)
{
	c->losses++;
	pl_log("CN %u lost (%s)", c->id, why);
	cn_reset(c);
}

/* A good PRes of CN c with NMT state nmt: threshold counter and boot steps. */
static void pres_seen(struct mn_cn *c, uint8_t nmt)
{
	c->nmt = nmt;
	if (c->thr)
		c->thr--;
	c->pres_ok++;
	if (c->step == CN_OPERATIONAL && c->nmt != ST_OPERATIONAL) {
		c->fallbacks++;
		lost(c, "left OPERATIONAL");  /* e.g. restarted within the threshold */
	} else if (fell_back(c, nmt)) {
		return;
	} else if (c->step == CN_ENABLE_RTO && c->nmt == ST_RTO)
		set_step(c, CN_START);
	else if (c->step == CN_START && c->nmt == ST_OPERATIONAL) {
		set_step(c, CN_OPERATIONAL);
		c->boots++;
		pl_log("CN %u OPERATIONAL (cycle %u)", c->id, (unsigned)mn.st.cycles);
	}
}

static void on_pres(struct mn_cn *c, const uint8_t *f)
{
	int n = rd16(f + 22);
	c->rs = f[19] & 7;
	memcpy(c->pres, f + 24, n < PRES_PAYLOAD ? n : PRES_PAYLOAD);
	pres_seen(c, f[17]);
}

/* A PRes that did not come: threshold counter +8, lost at the threshold. */
static void pres_missed(struct mn_cn *c)
{
	c->pres_miss++;
	c->thr += 8;
	if (c->thr >= mn.threshold)
		lost(c, "PRes timeout");
}

static void update_mn_state(void);

static void run_cycle(void)
{
	uint64_t t0 = pl_now();
	mn.st.cycles++;
	if (pl.nmt != ST_PREOP1) {
		send_soc();
		for (int i = 0; i < mn.ncns; i++) {
			struct mn_cn *c = &mn.cn[i];
			if (!c->in_iso)
				continue;
			send_preq(c);
			awaiting = c;
			uint64_t sent = pl_now(), tmo = pl_us_to_cycles(mn.pres_timeout_us);
			while (awaiting && pl_now() - sent < tmo) {
				static uint8_t buf[1536];
				int len = pl_eth_recv(buf, sizeof(buf));
				if (len && (pl.cnt.rx_pl++, !pl_check_frame(buf, len)))
					mn_frame(buf, len);
			}
			if (awaiting) {
				awaiting = 0;
				pres_missed(c);
			} else {
				uint32_t us = pl_cycles_to_us(pl_now() - sent);
				if (us < c->lat_min_us || !c->lat_min_us) c->lat_min_us = us;
				if (us > c->lat_max_us) c->lat_max_us = us;
				c->lat_sum_us += us;
			}
		}
	}
	send_soa();
	update_mn_state();
	uint32_t busy = pl_cycles_to_us(pl_now() - t0);
	if (busy > mn.st.busy_max_us)
		mn.st.busy_max_us = busy;
	if (timer0_ev_pending_read() & 1)
		mn.st.overruns++;   /* the next cycle is already due: this one ran too long */
}

/* MN state follows its CNs: PreOp2 once every configured CN answered IdentRequest (or after
 * 20 cycles), Operational once every CN that is in the cycle is operational. */
/* Boot step timeouts (MN_STEP_TIMEOUT_CYCLES; CN_SDO: the SDO client's own limit). The
 * StatusRequest step counts from the MN's PreOp2: before it there is no SoC to reach PreOp2. */
static void supervise(void)
{
	for (int i = 0; i < mn.ncns; i++) {
		struct mn_cn *c = &mn.cn[i];
		if (c->step == CN_STATUS && pl.nmt == ST_PREOP1)
			c->step_cycle = mn.st.cycles;
		if ((c->step == CN_STATUS || c->step == CN_ENABLE_RTO || c->step == CN_START) &&
		    mn.st.cycles - c->step_cycle > MN_STEP_TIMEOUT_CYCLES)
			boot_failed(c, c->step == CN_STATUS ? "no PreOp2 in %u cycles (0x%02x)" :
				    "still 0x%02x after %u cycles", c->step == CN_STATUS ?
				    MN_STEP_TIMEOUT_CYCLES : c->nmt, c->step == CN_STATUS ? c->nmt :
				    MN_STEP_TIMEOUT_CYCLES);
	}
}

static void update_mn_state(void)
{
	int identified = 0, oper = 0, iso = 0;
	supervise();
	for (int i = 0; i < mn.ncns; i++) {
		identified += mn.cn[i].step > CN_IDENT && mn.cn[i].step != CN_REFUSED;
		iso += mn.cn[i].in_iso;
		oper += mn.cn[i].step == CN_OPERATIONAL;
	}
	if (pl.nmt == ST_PREOP1 && (identified == mn.ncns || mn.st.cycles > 20))
		pl_set_state(ST_PREOP2);
	if (pl.nmt == ST_PREOP2 && iso && oper == iso && oper == identified) {
		pl_set_state(ST_RTO);
		pl_set_state(ST_OPERATIONAL);
		if (oper == mn.ncns && !mn.st.boot_done)
			mn.st.boot_done = pl_now();
	}
	if (!mn.st.boot_done && oper == mn.ncns)
		mn.st.boot_done = pl_now();
}

void mn_frame(const uint8_t *f, int len)
{
	uint8_t mt = f[PL_O_MTYP], src = f[PL_O_SRC];
	struct mn_cn *c = mn_find(src);
	if (mt == MT_PRES) {
		if (mn.hw_soc)
			return;               /* the engine collects PRes (its registers, iso_tick) */
		if (c && c == awaiting) {
			awaiting = 0;
			on_pres(c, f);
		} else {
			mn.st.late_pres++;
		}
		return;
	}
	if (mt != MT_ASND)
		return;
	if (f[PL_O_DST] == PL_NODE_BCAST) {
		/* DS 301 sends IdentResponse / StatusResponse to 255: taken only from the node
		 * the MN invited for that service (other broadcast ASnd is not for the MN) */
		if (f[17] != SV_IDENT && f[17] != SV_STATUS)
			return;
		if (!c || c->invited != f[17] || mn.st.cycles - c->invited_cycle > MN_INVITE_CYCLES) {
			mn.st.uninvited++;
			return;
		}
		c->invited = 0;               /* one answer per invitation */
	} else if (f[PL_O_DST] != PL_NODE_MN) {
		return;
	}
	if (!c) {
		mn.st.unexpected++;
		return;
	}
	switch (f[17]) {
	case SV_IDENT:
		if (len < 64) { pl.cnt.truncated++; return; }
		memcpy(c->mac, f + 6, 6);
		c->rs = f[19] & 7;
		c->nmt = f[20];
		c->response_ns = rd32(f + 34);
		c->mtu = rd16(f + 28);
		if (c->step == CN_IDENT && c->response_ns > mn.response_ns) {
			/* it cannot answer within what this cycle was planned with (pl mn -r) */
			pl_log("CN %u refused: ResponseTime %u ns > %u ns", c->id,
			       (unsigned)c->response_ns, (unsigned)mn.response_ns);
			set_step(c, CN_REFUSED);
		} else if (c->step == CN_IDENT && c->mtu > mn.mtu) {
			/* its async frames may not fit the slot the cycle was planned with (pl mn -m) */
			pl_log("CN %u refused: MTU %u > %u", c->id, (unsigned)c->mtu,
			       (unsigned)mn.mtu);
			set_step(c, CN_REFUSED);
		} else if (c->step == CN_IDENT && nmt_rank(c->nmt) > nmt_rank(ST_PREOP2)) {
			/* lost by the MN (e.g. PRes missed) but never out of READY_TO_OPERATE /
			 * OPERATIONAL itself: it would never show the PRE_OPERATIONAL_2 of the status
			 * step, so the boot would fail for ever; reset its communication first */
			pl_log("CN %u still %s: reset communication", c->id, pl_state_name(c->nmt));
			c->reset_pending = 1;
		} else if (c->step == CN_IDENT) {
			pl_log("CN %u identified (%s)", c->id, pl_state_name(c->nmt));
			set_step(c, CN_STATUS);
		}
		break;
	case SV_STATUS:
		c->nmt = f[20];
		c->rs = f[19] & 7;
		if (fell_back(c, c->nmt))
			break;
		if (c->step == CN_STATUS && c->nmt == ST_PREOP2) {
			c->in_iso = 1;
			c->thr = 0;
			c->cfg_k = 0;
			set_step(c, CN_SDO);
		}
		break;
	case SV_SDO:
		sdo_client_rx(c, f, len);
		if (c->step == CN_SDO && !c->sdo_cmd) {  /* (a failed one went to boot_failed) */
			struct cdc_xfer x;
			if (!cdc_transfer(c->id, mn.cycle_us, c->cfg_k, &x)) {
				if (cdc_node(c->id))
					pl_log("CN %u configured from the .cdc (%u transfers)", c->id,
					       c->cfg_k);
				set_step(c, CN_ENABLE_RTO);
			}
		}
		break;
	default:
		mn.st.unexpected++;
	}
}

#ifdef CSR_PL_ISO_BASE
/* The isochronous phase in gateware (cores/powerlink/mn_iso.py, registers pl_iso): SoC on the
 * clock grid, PReq per slot (slot i = mn.cn[i]) with the setpoints written here, PRes
 * collected into pres<i>/feedback<i>, SoA with the service planned here.  The firmware runs
 * once per cycle when soa_count moves: it sends its own async frame if the SoA announced
 * one, takes the PRes results (boot steps, threshold counters), and plans the next cycle. */
#include <roboy/pl_iso_regs.h>
#define IADDR(REG, i) (CSR_PL_ISO_##REG##0_ADDR + (i) * PL_ISO_##REG##_STRIDE)
#define IFIELD(v, REG, F) (((v) >> PL_ISO_##REG##_##F##_OFFSET) & ((1u << PL_ISO_##REG##_##F##_SIZE) - 1))
#define SP_WORDS (PREQ_PAYLOAD / 4)
#define PL_MN_SEND_NS 20000    /* send_own() building the frame + LiteEth starting it */
#define PL_VETH_COPY_NS_PER_BYTE 60  /* a staged PC frame into LiteEth's TX slot (word copies) */
#define FB_WORDS (PRES_PAYLOAD / 4)

static uint32_t iso_soa, iso_ok[MN_MAX_CNS], iso_miss[MN_MAX_CNS];
static uint32_t iso_soc_minus_soa;     /* cycles - soa_count between cycles (a stopped run
					* can leave a SoC without its SoA) */

/* LiteEth's RX filter: PRes only while the engine collects them (then they would just fill
 * the RX slots, and a firmware held up by the console would find no slot for a CN's ASnd) */
static void rx_filter(int pres)
{
#ifdef CSR_HOSTETHMAC_BASE
	uint32_t unicast = 0;             /* the bridge forwards the CNs' frames to the PC's MAC */
#else
	uint32_t unicast = 1;
#endif
	pl_iso_rx_filter_write((uint32_t)pres << CSR_PL_ISO_RX_FILTER_PRES_OFFSET |
			       unicast << CSR_PL_ISO_RX_FILTER_UNICAST_OFFSET);
}

static void iso_stop(void)
{
	pl_iso_ctrl_write(0);
	mn.hw_soc = 0;
	pl_eth_ignore = 0;
	rx_filter(0);
}

static void iso_ctrl(int run)
{
	pl_iso_ctrl_write((uint32_t)run << CSR_PL_ISO_CTRL_RUN_OFFSET |
			  (uint32_t)plan.svid << CSR_PL_ISO_CTRL_SOA_SVID_OFFSET |
			  (uint32_t)plan.target << CSR_PL_ISO_CTRL_SOA_TARGET_OFFSET |
			  (uint32_t)pl.nmt << CSR_PL_ISO_CTRL_MN_NMT_OFFSET);
}

/* Slots and PReq payloads for the next cycle (payload byte 4k = bits 7:0 of word k). */
static void iso_slots(void)
{
	for (int i = 0; i < mn.ncns; i++) {
		struct mn_cn *c = &mn.cn[i];
		int rd = pl.nmt == ST_OPERATIONAL && c->step == CN_OPERATIONAL;
		csr_write_simple((uint32_t)c->id << PL_ISO_SLOT_NODE_ID_OFFSET |
				 (uint32_t)c->in_iso << PL_ISO_SLOT_ENABLE_OFFSET |
				 (uint32_t)rd << PL_ISO_SLOT_RD_OFFSET, IADDR(SLOT, i));
		uint8_t p[PREQ_PAYLOAD];
		for (int m = 0; m < PL_MOTORS; m++) {
			wr32(p + m * PREQ_MOTOR_BYTES, c->setpoint[m]);
			p[m * PREQ_MOTOR_BYTES + 4] = c->mode[m];
		}
		unsigned long w0 = CSR_PL_ISO_SETPOINTS0_W0_ADDR + 4 * SP_WORDS * i;
		for (int k = 0; k < SP_WORDS; k++)
			csr_write_simple(rd32(p + 4 * k), w0 + 4 * k);
	}
}

/* Last PRes payload of slot i into c->pres (for `pl motors`). */
void mn_iso_feedback(int i)
{
	unsigned long w0 = CSR_PL_ISO_FEEDBACK0_W0_ADDR + 4 * FB_WORDS * i;
	for (int k = 0; k < FB_WORDS; k++)
		wr32(mn.cn[i].pres + 4 * k, csr_read_simple(w0 + 4 * k));
}

/* PRes results of the cycle just ended, from the counters' differences. */
static void iso_results(void)
{
	for (int i = 0; i < mn.ncns; i++) {
		struct mn_cn *c = &mn.cn[i];
		uint32_t ok = csr_read_simple(IADDR(PRES_OK, i));
		uint32_t miss = csr_read_simple(IADDR(PRES_MISS, i));
		uint32_t dok = ok - iso_ok[i], dmiss = miss - iso_miss[i];
		iso_ok[i] = ok;
		iso_miss[i] = miss;
		if (!c->in_iso)
			continue;
		if (dok) {
			/* low word of the 33-bit pres<i>: nmt, flags, rs, thr */
			uint32_t pr = csr_read_simple(IADDR(PRES, i) + 4);
			uint32_t lat = csr_read_simple(IADDR(LAT, i));
			c->rs = IFIELD(pr, PRES, RS) & 7;
			c->lat_clk = IFIELD(lat, LAT, LAST);
			if (c->lat_clk > c->lat_max_clk)
				c->lat_max_clk = c->lat_clk;
			while (dok-- && c->in_iso)
				pres_seen(c, IFIELD(pr, PRES, NMT));
		}
		while (dmiss-- && c->in_iso)
			pres_missed(c);
	}
}

static void iso_start(void)
{
	timer0_en_write(0);
	for (int i = 0; i < mn.ncns; i++) {
		iso_ok[i] = csr_read_simple(IADDR(PRES_OK, i));
		iso_miss[i] = csr_read_simple(IADDR(PRES_MISS, i));
	}
	iso_soa = pl_iso_soa_count_read();
	iso_soc_minus_soa = pl_iso_cycles_read() - iso_soa;
	iso_slots();
	plan_async();
	iso_ctrl(1);
	mn.hw_soc = 1;
	pl_eth_ignore = 1 << MT_PRES;      /* the engine collects them */
	rx_filter(1);
}

static void iso_tick(void)
{
	if (!mn.hw_soc) {
		iso_start();
		return;
	}
	uint32_t n = pl_iso_soa_count_read();
	if (n == iso_soa)
		return;
	cycles_missed(n - iso_soa - 1);        /* cycles the firmware did not follow */
	iso_soa = n;
	uint64_t t0 = pl_now();
	/* the MN's async frame the SoA just announced, if it still fits before the next SoC:
	 * a firmware held up (console output) must not send into the isochronous phase, where
	 * the gateware's frames win and its frame would be lost; it is planned again instead.
	 * The MN's own frames (NMT commands, expedited SDO) are minimum-size frames: the
	 * engine's async gate (async_guard, one such frame) shuts that long before the next
	 * slot, so the check is the gate's plus the time to build and hand the frame to
	 * LiteEth (a frame the gate shuts out is lost, counted in async_blocked). */
	uint64_t deadline = pl_iso_soc_ts_read() + pl_iso_cycle_ticks_read() -
			    pl_iso_async_guard_read() -
			    PL_MN_SEND_NS / (1000000000 / CONFIG_CLOCK_FREQUENCY);
#ifdef CSR_HOSTETHMAC_BASE
	/* a PC frame may be longer than the gate's one minimum frame: its whole wire time and
	 * its copy into LiteEth must end before the gate shuts */
	if (plan.own == OWN_VETH) {
		int len = veth_mn_staged_len();
		deadline -= (pl_wire_ns(len) - pl_wire_ns(60) + len * PL_VETH_COPY_NS_PER_BYTE) /
			    (1000000000 / CONFIG_CLOCK_FREQUENCY);
	}
#endif
	/* and only if that SoA carried the plan: a ctrl write that came after the SoA had
	 * started (firmware late) leaves the slot to whomever the older plan invited */
	uint32_t sl = pl_iso_soa_last_read();
	int as_planned = (uint8_t)(sl >> CSR_PL_ISO_SOA_LAST_SVID_OFFSET) == plan.svid &&
			 (uint8_t)(sl >> CSR_PL_ISO_SOA_LAST_TARGET_OFFSET) == plan.target;
	if (pl_iso_cycles_read() - n == iso_soc_minus_soa && pl_now() < deadline && as_planned) {
		send_own();
	} else if (plan.sel) {
		mn.st.async_late++;
		plan.sel = 0;
	}
#ifdef CSR_HOSTETHMAC_BASE
	else if (plan.own == OWN_VETH) {
		mn.st.async_late++;
		veth_mn_not_sent();
		plan.own = 0;
	}
#endif
	mn.st.cycles++;
	iso_results();
	update_mn_state();
	iso_slots();
	plan_async();
	iso_ctrl(1);
	uint32_t busy = pl_cycles_to_us(pl_now() - t0);
	if (busy > mn.st.busy_max_us)
		mn.st.busy_max_us = busy;
}
#endif

void mn_tick(void)
{
#ifdef CSR_PL_ISO_BASE
	if (pl.nmt != ST_PREOP1) {
		iso_tick();
		return;
	}
#endif
	if (!(timer0_ev_pending_read() & 1))
		return;
	timer0_ev_pending_write(1);
	/* A cycle found late (the console held the firmware up) is skipped, not started now:
	 * its SoA would go out at a random time, e.g. into a CN's answer to the previous SoA
	 * (a collision, seen as a bad FCS on the hub). The timer keeps the grid, the next cycle
	 * starts on it. Late = more than an eighth of the cycle after the timer's reload. */
	timer0_update_value_write(1);
	uint32_t reload = timer0_reload_read(), left = timer0_value_read();
	if (reload - left > reload / 8) {
		cycles_missed(1);
		return;
	}
	cycles_missed(0);
	run_cycle();
}
#endif
