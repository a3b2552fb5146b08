/* The MN's motor service on the host port (soc/hostport.py's mailbox; docs/host.md).
 *
 * A command datagram is taken whole or not at all (host_parse: protocol.parse_command's
 * rules in its order, tests/host/test_mnport.py compares the two on random datagrams); an
 * accepted one writes the MN's setpoint table (what `pl set` writes), so it goes out in the
 * next PReqs the firmware plans. After each MN cycle the feedback (every feedback_every
 * cycles) goes to the last accepted sender, and the host watchdog is checked.
 *
 * An SDO request (magic RBYS) starts the MN's SDO client to that CN (the same one `pl sdo`
 * and the boot configuration use: ASnd in the async phase, never the isochronous one); its
 * result goes back to the request's sender when the transfer ends. One per CN at a time.
 *
 * Cost on the MN loop: one CSR read per pass while no datagram waits and no PC is known. */
#include <stdint.h>
#include <string.h>

#ifndef HOST_PARSER_ONLY
#include <generated/csr.h>
#endif
/* the parser alone for the host's test harness (-DHOST_PARSER_ONLY), all of it in an MN with
 * the host port, nothing in a build without one (a CN) */
#if defined(HOST_PARSER_ONLY) || defined(CSR_HOSTPORT_BASE)
#include "host_proto.h"
#include "pl_host.h"

static inline uint16_t get16(const uint8_t *p) { return p[0] | (p[1] << 8); }
static inline uint32_t get32(const uint8_t *p)
{
	return p[0] | (p[1] << 8) | (p[2] << 16) | ((uint32_t)p[3] << 24);
}

/* RFC 1982 on 32 bits: seq after last (protocol.seq_newer) */
static int seq_newer(uint32_t seq, uint32_t last)
{
	uint32_t d = seq - last;
	return d != 0 && d < 0x80000000u;
}

static int known_node(const uint8_t *nodes, int nnodes, uint8_t id)
{
	for (int i = 0; i < nnodes; i++)
		if (nodes[i] == id)
			return 1;
	return 0;
}

int host_parse(const uint8_t *d, int len, int have_last, uint32_t last_seq,
	       const uint8_t *nodes, int nnodes, struct host_cmd *cmd)
{
	if (len > HOST_MAX_COMMAND)
		return HOST_REJ_OVERSIZED;
	if (len < HOST_CMD_SIZE)
		return HOST_REJ_SHORT;
	if (get32(d + HOST_CMD_MAGIC) != HOST_CMD_MAGIC_WORD)
		return HOST_REJ_MAGIC;
	if (d[HOST_CMD_VERSION] != HOST_VERSION)
		return HOST_REJ_VERSION;
	int count = d[HOST_CMD_COUNT];
	if (len != HOST_CMD_SIZE + count * HOST_ENTRY_SIZE || count > HOST_MAX_ENTRIES)
		return HOST_REJ_LENGTH;
	if (d[HOST_CMD_FLAGS])
		return HOST_REJ_FLAGS;
	if (get16(d + HOST_CMD_RESERVED))
		return HOST_REJ_RESERVED;
	uint16_t wd = get16(d + HOST_CMD_WATCHDOG_MS);
	if (wd && (wd < HOST_WATCHDOG_MIN || wd > HOST_WATCHDOG_MAX))
		return HOST_REJ_WATCHDOG;
	for (int k = 0; k < count; k++) {
		const uint8_t *e = d + HOST_CMD_SIZE + k * HOST_ENTRY_SIZE;
		if (!known_node(nodes, nnodes, e[HOST_ENTRY_NODE]))
			return HOST_REJ_NODE;
		if (e[HOST_ENTRY_MOTOR] >= HOST_MOTORS)
			return HOST_REJ_MOTOR;
		if (e[HOST_ENTRY_MODE] > 3 && e[HOST_ENTRY_MODE] != HOST_MODE_DISABLE)
			return HOST_REJ_MODE;
		if (e[HOST_ENTRY_RESERVED])
			return HOST_REJ_RESERVED;
	}
	uint32_t seq = get32(d + HOST_CMD_SEQ);
	/* last: a stale datagram is still checked whole first (the most specific reason) */
	if (have_last && !seq_newer(seq, last_seq))
		return HOST_REJ_STALE;
	cmd->seq = seq;
	cmd->count = count;
	cmd->feedback_every = d[HOST_CMD_FEEDBACK_EVERY];
	cmd->watchdog_ms = wd;
	return HOST_OK;
}

static uint64_t get64(const uint8_t *p) { return get32(p) | (uint64_t)get32(p + 4) << 32; }

int host_sdo_parse(const uint8_t *d, int len, const uint8_t *nodes, int nnodes,
		   struct host_sdo *q)
{
	if (len != HOST_SDOQ_SIZE)
		return HOST_SREJ_LENGTH;
	if (d[HOST_SDOQ_VERSION] != HOST_VERSION)
		return HOST_SREJ_VERSION;
	uint8_t op = d[HOST_SDOQ_OP], w = d[HOST_SDOQ_WIDTH];
	if (op > 1)
		return HOST_SREJ_OP;
	if (!known_node(nodes, nnodes, d[HOST_SDOQ_NODE]))
		return HOST_SREJ_NODE;
	uint64_t v = get64(d + HOST_SDOQ_VALUE);
	if (op == 1 ? (w != 1 && w != 2 && w != 4 && w != 8) || (w < 8 && v >> (8 * w))
		    : w || v)
		return HOST_SREJ_WIDTH;
	uint16_t index = get16(d + HOST_SDOQ_INDEX);
	if (op == 1 && (index == HOST_SDO_MOTOR_OBJECT0 || index == HOST_SDO_MOTOR_OBJECT1))
		return HOST_SREJ_MOTOR;
	if (d[HOST_SDOQ_RESERVED])
		return HOST_SREJ_RESERVED;
	q->op = op;
	q->node = d[HOST_SDOQ_NODE];
	q->width = w;
	q->sub = d[HOST_SDOQ_SUB];
	q->index = index;
	q->tag = get32(d + HOST_SDOQ_TAG);
	q->value = v;
	return HOST_OK;
}

void host_entry(const uint8_t *d, int k, struct host_entry *e)
{
	const uint8_t *p = d + HOST_CMD_SIZE + k * HOST_ENTRY_SIZE;
	e->node = p[HOST_ENTRY_NODE];
	e->motor = p[HOST_ENTRY_MOTOR];
	e->mode = p[HOST_ENTRY_MODE];
	e->setpoint = (int32_t)get32(p + HOST_ENTRY_SETPOINT);
}

#if !defined(HOST_PARSER_ONLY) && defined(CSR_ETHMAC_BASE)
#include <stdio.h>
#include <generated/mem.h>
#include <generated/soc.h>

#include "pl.h"
#include "pl_mn.h"

#define NS_PER_TICK (1000000000 / CONFIG_CLOCK_FREQUENCY)

static struct {
	uint32_t rx, accepted, rej[HOST_REJ_COUNT], fb_sent, fb_skipped, wd_trips;
	uint32_t last_seq, peer_ip;
	uint16_t peer_port, watchdog_ms;
	uint8_t have_last;                   /* a seq to be newer than (not after boot / trip) */
	uint8_t have_peer, armed, tripped, every, fb_count;
	uint64_t last_cmd;                   /* pl_now() of the last accepted command */
	uint32_t cycle;                      /* mn.st.cycles at the last host_cycle */
	uint16_t commanded[MN_MAX_CNS];      /* motors the PC set (bit m): disabled on a trip */
	int32_t sent_sp[MN_MAX_CNS][PL_MOTORS]; /* setpoints of the PReqs of the cycle just run */
	uint32_t pres_ok[MN_MAX_CNS];        /* c->pres_ok at the last cycle: PRes this cycle? */
} host = {.watchdog_ms = HOST_WATCHDOG_MS, .every = HOST_FEEDBACK_EVERY};

static uint8_t buf[HOST_MAX_DATAGRAM];   /* a command in, then each feedback part out */

/* SDO requests: per CN the one running (or its result waiting for the TX buffer); `extra`
 * holds one immediate answer (busy, offline) to a request that found its CN's slot taken. */
enum { SDO_FREE, SDO_RUNNING, SDO_ANSWER };
struct sdo_slot {
	uint8_t state, status, width;
	struct host_sdo q;
	uint32_t ip, abort;
	uint16_t port;
	uint64_t value;
};
static struct sdo_slot sdo[MN_MAX_CNS], sdo_extra;
static struct {
	uint32_t rx, started, answered, lost, rej[HOST_SREJ_COUNT];
} sdo_st;

/* Words from/to the mailbox's memories (uncached I/O: word accesses, little-endian) */
static void copy_in(uint8_t *dst, int len)
{
	volatile uint32_t *src = (volatile uint32_t *)HOSTRX_BASE;
	for (int i = 0; i < len; i += 4)
		wr32(dst + i, src[i / 4]);
}

static void copy_out(const uint8_t *src, int len)
{
	volatile uint32_t *dst = (volatile uint32_t *)HOSTTX_BASE;
	for (int i = 0; i < len; i += 4)
		dst[i / 4] = rd32(src + i);
}

/* One datagram out of the mailbox's TX buffer (the caller saw tx_busy clear). */
static void send_datagram(const uint8_t *p, int n, uint32_t ip, uint16_t port)
{
	copy_out(p, n);
	hostport_tx_ip_write(ip);
	hostport_tx_port_write(port);
	hostport_tx_length_write(n);
	hostport_tx_start_write(1);
}

static int cn_ids(uint8_t *ids)
{
	for (int i = 0; i < mn.ncns; i++)
		ids[i] = mn.cn[i].id;
	return mn.ncns;
}

static void sdo_answer(struct sdo_slot *s, int status)
{
	s->status = status;
	s->state = SDO_ANSWER;
}

static void on_sdo(int len)
{
	uint8_t ids[MN_MAX_CNS];
	struct host_sdo q;
	sdo_st.rx++;
	if (len == HOST_SDOQ_SIZE)
		copy_in(buf, len);
	int r = host_sdo_parse(buf, len, ids, cn_ids(ids), &q);
	if (r != HOST_OK) {
		sdo_st.rej[r]++;
		return;
	}
	struct mn_cn *c = mn_find(q.node);
	struct sdo_slot *s = &sdo[c - mn.cn];
	int status = -1;
	if (s->state != SDO_FREE)
		status = HOST_SDO_BUSY;             /* the PC's earlier request to it */
	else if ((r = mn_sdo_start(c, q.op, q.index, q.sub, q.value, q.width)))
		/* busy: its boot configuration, or the console's transfer */
		status = r == MN_SDO_OFFLINE ? HOST_SDO_OFFLINE : HOST_SDO_BUSY;
	if (status >= 0 && s->state != SDO_FREE) {
		if (sdo_extra.state != SDO_FREE) {  /* one immediate answer waits already */
			sdo_st.lost++;
			return;
		}
		s = &sdo_extra;
	}
	s->q = q;
	s->ip = hostport_rx_ip_read();
	s->port = hostport_rx_port_read();
	s->value = s->abort = s->width = 0;
	if (status >= 0) {
		sdo_answer(s, status);
		return;
	}
	s->state = SDO_RUNNING;
	sdo_st.started++;
}

/* A finished transfer's result (mn_sdo_start's contract: c->sdo_result 0, abort, ~0). */
static void sdo_check(void)
{
	for (int i = 0; i < mn.ncns; i++) {
		struct sdo_slot *s = &sdo[i];
		struct mn_cn *c = &mn.cn[i];
		if (s->state != SDO_RUNNING || mn_sdo_busy(c))
			continue;
		if (c->sdo_result == 0xFFFFFFFF) {
			sdo_answer(s, HOST_SDO_TIMEOUT);
		} else if (c->sdo_result) {
			s->abort = c->sdo_result;
			sdo_answer(s, HOST_SDO_ABORT);
		} else {
			if (!s->q.op) {
				s->value = c->sdo_value;
				s->width = c->sdo_size;
			}
			sdo_answer(s, HOST_SDO_OK);
		}
	}
}

/* One waiting answer per pass, when the TX buffer is free (feedback is never held up). */
static void sdo_send(void)
{
	static uint8_t out[(HOST_SDOR_SIZE + 3) & ~3];
	struct sdo_slot *s = sdo_extra.state == SDO_ANSWER ? &sdo_extra : 0;
	for (int i = 0; i < mn.ncns && !s; i++)
		if (sdo[i].state == SDO_ANSWER)
			s = &sdo[i];
	if (!s || hostport_tx_busy_read())
		return;
	memset(out, 0, sizeof(out));
	wr32(out + HOST_SDOR_MAGIC, HOST_SDR_MAGIC_WORD);
	out[HOST_SDOR_VERSION] = HOST_VERSION;
	out[HOST_SDOR_OP] = s->q.op;
	out[HOST_SDOR_NODE] = s->q.node;
	out[HOST_SDOR_STATUS] = s->status;
	wr32(out + HOST_SDOR_TAG, s->q.tag);
	out[HOST_SDOR_INDEX] = s->q.index & 0xFF;
	out[HOST_SDOR_INDEX + 1] = s->q.index >> 8;
	out[HOST_SDOR_SUB] = s->q.sub;
	out[HOST_SDOR_WIDTH] = s->width;
	wr32(out + HOST_SDOR_ABORT, s->abort);
	wr32(out + HOST_SDOR_VALUE, (uint32_t)s->value);
	wr32(out + HOST_SDOR_VALUE + 4, (uint32_t)(s->value >> 32));
	send_datagram(out, HOST_SDOR_SIZE, s->ip, s->port);
	s->state = SDO_FREE;
	sdo_st.answered++;
}

static void on_command(int len)
{
	uint8_t ids[MN_MAX_CNS];
	struct host_cmd cmd;
	host.rx++;
	if (len <= HOST_MAX_COMMAND)
		copy_in(buf, len);
	int r = host_parse(buf, len, host.have_last, host.last_seq, ids, cn_ids(ids), &cmd);
	if (r != HOST_OK) {
		host.rej[r]++;
		return;
	}
	for (int k = 0; k < cmd.count; k++) {
		struct host_entry e;
		host_entry(buf, k, &e);
		struct mn_cn *c = mn_find(e.node);
		c->setpoint[e.motor] = e.setpoint;
		c->mode[e.motor] = e.mode;
		host.commanded[c - mn.cn] |= 1u << e.motor;
	}
	if (cmd.feedback_every)
		host.every = cmd.feedback_every;
	if (cmd.watchdog_ms)
		host.watchdog_ms = cmd.watchdog_ms;
	host.accepted++;
	host.last_seq = cmd.seq;
	host.have_last = 1;
	host.peer_ip = hostport_rx_ip_read();
	host.peer_port = hostport_rx_port_read();
	host.have_peer = 1;
	host.armed = 1;
	host.tripped = 0;
	host.last_cmd = pl_now();
}

/* A silent PC: every motor it commanded disabled in the next PReqs, FB_SAFE until it speaks
 * again (and any seq is taken then: the PC program may have restarted). */
static void watchdog(void)
{
	if (!host.armed ||
	    pl_now() - host.last_cmd < pl_us_to_cycles(host.watchdog_ms * 1000u))
		return;
	for (int i = 0; i < mn.ncns; i++)
		for (int m = 0; m < PL_MOTORS; m++)
			if (host.commanded[i] >> m & 1)
				mn.cn[i].mode[m] = HOST_MODE_DISABLE;
	host.armed = 0;
	host.tripped = 1;
	host.have_last = 0;
	host.wd_trips++;
}

static int fb_header(int part, int parts, int nodes)
{
	uint64_t soc;
	memset(buf, 0, HOST_FB_SIZE);
	wr32(buf + HOST_FB_MAGIC, HOST_FB_MAGIC_WORD);
	buf[HOST_FB_VERSION] = HOST_VERSION;
	buf[HOST_FB_FLAGS] = host.tripped ? HOST_FB_SAFE : 0;
	buf[HOST_FB_PART] = part;
	buf[HOST_FB_PARTS] = parts;
	wr32(buf + HOST_FB_SEQ_ACK, host.accepted ? host.last_seq : 0);
	/* the engine's own cycle count and SoC time (the firmware may not have followed every
	 * cycle: console output); the firmware MN's own otherwise */
	uint32_t cycle = mn.st.cycles;
	soc = mn.st.last_soc;
#ifdef CSR_PL_ISO_BASE
	if (mn.hw_soc) {
		cycle = pl_iso_cycles_read();
		soc = pl_iso_soc_ts_read();
	}
#endif
	wr32(buf + HOST_FB_CYCLE, cycle);
	soc *= NS_PER_TICK;
	wr32(buf + HOST_FB_TIME_NS, (uint32_t)soc);
	wr32(buf + HOST_FB_TIME_NS + 4, (uint32_t)(soc >> 32));
	uint32_t rej = 0;
	for (int r = 0; r < HOST_REJ_COUNT; r++)
		rej += host.rej[r];
	wr32(buf + HOST_FB_REJECTED, rej);
	buf[HOST_FB_NODES] = nodes;
	return HOST_FB_SIZE;
}

static int node_block(int i, uint8_t *p)
{
	struct mn_cn *c = &mn.cn[i];
	int motors = c->preq_motors;
#ifdef CSR_PL_ISO_BASE
	if (mn.hw_soc)
		mn_iso_feedback(i);
#endif
	p[HOST_NODE_NODE] = c->id;
	p[HOST_NODE_NMT] = c->nmt;
	p[HOST_NODE_MOTORS] = motors;
	p[HOST_NODE_FLAGS] = c->pres_ok != host.pres_ok[i] ? HOST_FB_NODE_PRES : 0;
	p += HOST_NODE_SIZE;
	for (int m = 0; m < motors; m++, p += HOST_MOTOR_SIZE) {
		/* the PRes record is the feedback record's first 12 bytes, same layout */
		memcpy(p, c->pres + m * PRES_MOTOR_BYTES, PRES_MOTOR_BYTES);
		wr32(p + HOST_MOTOR_SETPOINT, host.sent_sp[i][m]);
	}
	return HOST_NODE_SIZE + motors * HOST_MOTOR_SIZE;
}

static int node_size(int i) { return HOST_NODE_SIZE + mn.cn[i].preq_motors * HOST_MOTOR_SIZE; }

/* The cycle's feedback in parts of <= HOST_MAX_DATAGRAM bytes (nodes never split); a part
 * that finds the previous one still sending is skipped and counted (never waited for). */
static void feedback(void)
{
	int parts = 0, i = 0;
	for (; i < mn.ncns || !parts; parts++) {      /* the cycle's part count first */
		int n = HOST_FB_SIZE;
		while (i < mn.ncns && n + node_size(i) <= HOST_MAX_DATAGRAM)
			n += node_size(i++);
	}
	i = 0;
	for (int part = 0; part < parts; part++) {
		int first = i, n = HOST_FB_SIZE;
		while (i < mn.ncns && n + node_size(i) <= HOST_MAX_DATAGRAM)
			n += node_size(i++);
		if (hostport_tx_busy_read()) {
			host.fb_skipped++;
			continue;
		}
		n = fb_header(part, parts, i - first);
		for (int k = first; k < i; k++)
			n += node_block(k, buf + n);
		send_datagram(buf, n, host.peer_ip, host.peer_port);
		host.fb_sent++;
	}
}

/* Once per MN cycle (after the firmware planned the next one). */
static void snapshot(void)
{
	for (int i = 0; i < mn.ncns; i++)
		memcpy(host.sent_sp[i], mn.cn[i].setpoint, sizeof(host.sent_sp[i]));
}

static void host_cycle(void)
{
	/* the setpoints of the cycle just run: the firmware MN sent the table as it is now;
	 * the gateware engine sent what the previous cycle's planning wrote (snapshot below,
	 * taken before any command of this pass is applied) */
	if (!mn.hw_soc)
		snapshot();
	watchdog();
	if (host.have_peer && ++host.fb_count >= host.every) {
		host.fb_count = 0;
		feedback();
	}
	if (mn.hw_soc)
		snapshot();
	for (int i = 0; i < mn.ncns; i++)
		host.pres_ok[i] = mn.cn[i].pres_ok;
}

void host_poll(void)
{
	/* the cycle first: its snapshot must not see a command applied after its planning */
	if (mn.st.cycles != host.cycle) {
		host.cycle = mn.st.cycles;
		if (host.have_peer || host.armed)
			host_cycle();
	}
	uint32_t st = hostport_rx_status_read();
	if (st & (1u << CSR_HOSTPORT_RX_STATUS_FULL_OFFSET)) {
		int len = st >> CSR_HOSTPORT_RX_STATUS_LENGTH_OFFSET &
			  ((1u << CSR_HOSTPORT_RX_STATUS_LENGTH_SIZE) - 1);
		/* the magic picks the datagram's rules (any other magic: a bad command) */
		if (len >= 4 && *(volatile uint32_t *)HOSTRX_BASE == HOST_SDO_MAGIC_WORD)
			on_sdo(len);
		else
			on_command(len);
		hostport_rx_release_write(1);
	}
	sdo_check();
	sdo_send();
}

int host_show(void)
{
	static const char *names[] = HOST_REJECT_NAMES;
	uint32_t ip = host.peer_ip;
	printf("rx=%u accepted=%u feedback=%u fb_skipped=%u watchdog_trips=%u gw_rx=%u "
	       "gw_full=%u gw_long=%u gw_tx=%u\n", (unsigned)host.rx, (unsigned)host.accepted,
	       (unsigned)host.fb_sent, (unsigned)host.fb_skipped, (unsigned)host.wd_trips,
	       (unsigned)hostport_rx_count_read(), (unsigned)hostport_rx_dropped_full_read(),
	       (unsigned)hostport_rx_dropped_long_read(), (unsigned)hostport_tx_count_read());
	for (int r = 0; r < HOST_REJ_COUNT; r++)
		printf("%s=%u%s", names[r], (unsigned)host.rej[r], r + 1 < HOST_REJ_COUNT ? " " : "\n");
	printf("sdo_rx=%u sdo_started=%u sdo_answered=%u sdo_lost=%u", (unsigned)sdo_st.rx,
	       (unsigned)sdo_st.started, (unsigned)sdo_st.answered, (unsigned)sdo_st.lost);
	static const char *snames[] = HOST_SDO_REJECT_NAMES;
	for (int r = 0; r < HOST_SREJ_COUNT; r++)
		printf(" %s=%u", snames[r], (unsigned)sdo_st.rej[r]);
	printf("\n");
	printf("host_watchdog=%s watchdog_ms=%u every=%u seq=%u peer=%u.%u.%u.%u:%u\n",
	       host.tripped ? "tripped" : host.armed ? "armed" : "idle",
	       (unsigned)host.watchdog_ms, (unsigned)host.every, (unsigned)host.last_seq,
	       (unsigned)(ip >> 24), (unsigned)(ip >> 16 & 255), (unsigned)(ip >> 8 & 255),
	       (unsigned)(ip & 255), (unsigned)host.peer_port);
	return 0;
}
#endif
#endif
