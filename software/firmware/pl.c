/* POWERLINK common part: frame reception + validation, dispatch to the CN or MN role,
 * state changes and an event log. Everything is polled from main()'s loop. */
#include <generated/csr.h>
#ifdef CSR_ETHMAC_BASE
#include <stdarg.h>
#include <stdio.h>
#include <string.h>
#include <generated/soc.h>

#include "pl.h"
#include "pl_eth.h"
#include "pl_host.h"
#include "sys.h"

struct pl_node pl;

#define LOG_LINES 32
#define LOG_LEN 96      /* a PDO refusal names its reason (pl_pdo.c) */
static char logbuf[LOG_LINES][LOG_LEN];
static unsigned int log_next, log_count;

uint64_t pl_now(void) { return sys_cycles(); }
uint64_t pl_us_to_cycles(uint32_t us) { return (uint64_t)us * (CONFIG_CLOCK_FREQUENCY / 1000000); }
uint32_t pl_cycles_to_us(uint64_t c) { return c / (CONFIG_CLOCK_FREQUENCY / 1000000); }

uint32_t pl_wire_ns(int len)
{
	return ((len < 60 ? 60 : len) + 4 + 8 + 12) * 80;   /* FCS, preamble+SFD, IFG; 80 ns/byte */
}

uint32_t pl_async_slot_ns(uint32_t mtu, uint32_t async_response_ns)
{
	/* a frame of 14 + mtu bytes right after the SoA, or an answer that starts
	 * async_response_ns after it and must pass the CN's gate (the guard before the SoC) */
	uint32_t frame = pl_wire_ns(14 + mtu), late = async_response_ns + PL_CN_ASYNC_GUARD_NS;
	return frame > late ? frame : late;
}

uint32_t pl_min_cycle_ns(int ncns, uint32_t response_ns, uint32_t mtu, uint32_t async_response_ns)
{
	/* the first IFG of the response is already in the PReq's wire time */
	uint32_t ifg = 12 * 80, extra = response_ns > ifg ? response_ns - ifg : 0;
	uint32_t per_cn = pl_wire_ns(24 + PREQ_PAYLOAD) + extra + pl_wire_ns(24 + PRES_PAYLOAD);
	return pl_wire_ns(60) + ncns * per_cn + pl_wire_ns(60) +
	       pl_async_slot_ns(mtu, async_response_ns);
}

const char *pl_state_name(uint8_t st)
{
	switch (st) {
	case ST_OFF: return "OFF";
	case ST_INIT: return "INITIALISING";
	case ST_RESET_APP: return "RESET_APPLICATION";
	case ST_RESET_COMM: return "RESET_COMMUNICATION";
	case ST_RESET_CONF: return "RESET_CONFIGURATION";
	case ST_NOT_ACTIVE: return "NOT_ACTIVE";
	case ST_PREOP1: return "PRE_OPERATIONAL_1";
	case ST_PREOP2: return "PRE_OPERATIONAL_2";
	case ST_RTO: return "READY_TO_OPERATE";
	case ST_OPERATIONAL: return "OPERATIONAL";
	case ST_STOPPED: return "STOPPED";
	case ST_BASIC_ETH: return "BASIC_ETHERNET";
	}
	return "?";
}

void pl_log(const char *fmt, ...)
{
	char *line = logbuf[log_next];
	uint32_t ms = pl_cycles_to_us(pl_now()) / 1000;
	int n = snprintf(line, LOG_LEN, "%6u.%03u ", (unsigned)(ms / 1000), (unsigned)(ms % 1000));
	va_list ap;
	va_start(ap, fmt);
	vsnprintf(line + n, LOG_LEN - n, fmt, ap);
	va_end(ap);
	log_next = (log_next + 1) % LOG_LINES;
	if (log_count < LOG_LINES)
		log_count++;
}

void pl_log_dump(void)
{
	unsigned int first = (log_next + LOG_LINES - log_count) % LOG_LINES;
	for (unsigned int i = 0; i < log_count; i++)
		printf("%s\n", logbuf[(first + i) % LOG_LINES]);
}

void pl_set_state(uint8_t st)
{
	if (st == pl.nmt)
		return;
	pl_log("nmt %s -> %s", pl_state_name(pl.nmt), pl_state_name(st));
	pl.nmt = st;
	pl.state_since = pl_now();
}

int pl_check_frame(const uint8_t *f, int len)
{
	static const uint8_t need[8] = {0, 36, 0, 24, 24, 23, 18, 0};  /* per MessageType */
	uint8_t mt = f[PL_O_MTYP];
	if (len > PL_MAX_FRAME) {
		pl.cnt.oversized++;
		return -1;
	}
	if (len < 17) {
		pl.cnt.truncated++;
		return -1;
	}
	if (mt >= 8 || !need[mt]) {
		pl.cnt.bad_mtyp++;
		return -1;
	}
	if (len < need[mt]) {
		pl.cnt.truncated++;
		return -1;
	}
	if (pl.drop_sdo && mt == MT_ASND && f[17] == SV_SDO) {
		/* a lost frame on demand: shows the SDO layer recovering from real loss */
		pl.drop_sdo--;
		pl.cnt.injected_drops++;
		return -1;
	}
	/* PReq/PRes carry a payload size: it must fit the frame and the 1490-byte limit */
	if ((mt == MT_PREQ || mt == MT_PRES) &&
	    (24 + rd16(f + 22) > len || rd16(f + 22) > PL_MAX_PAYLOAD)) {
		pl.cnt.truncated++;
		return -1;
	}
	return 0;
}

void pl_poll(void)
{
	static uint8_t buf[1536];
	if (pl.role == PL_ROLE_NONE)
		return;
	for (int budget = 0; budget < 4; budget++) {
		int len = pl_eth_recv(buf, sizeof(buf));
		if (!len)
			break;
		pl.cnt.rx_pl++;
		if (pl_check_frame(buf, len))
			continue;
		if (pl.role == PL_ROLE_CN)
			cn_frame(buf, len);
		else
			mn_frame(buf, len);
	}
	if (pl.role == PL_ROLE_CN)
		cn_tick();
	else
		mn_tick();
#ifdef CSR_HOSTPORT_BASE
	if (pl.role == PL_ROLE_MN)
		host_poll();          /* the host port's motor service (pl_host.c) */
#endif
}
#else
#include "pl.h"
/* no Ethernet in this build: nothing to poll */
void pl_poll(void) {}
#endif
