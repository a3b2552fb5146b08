/* Console commands of the POWERLINK node (`pl ...`). Output is line-oriented `key: value` /
 * `key=value` text so tests and people read the same thing. */
#include <generated/csr.h>
#ifdef CSR_ETHMAC_BASE
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "od.h"
#include "pl.h"
#include "pl_cdc.h"
#include "pl_eth.h"
#include "pl_host.h"
#include "pl_mn.h"
#include "pl_veth.h"
#include "shell.h"
#include "sys.h"

static void counters(void)
{
	const struct pl_counters *c = &pl.cnt;
	printf("rx=%u tx=%u rx_pl=%u foreign=%u not_for_us=%u ignored=%u hw_dropped=%u\n",
	       (unsigned)pl_eth_stats.rx, (unsigned)pl_eth_stats.tx, (unsigned)c->rx_pl,
	       (unsigned)pl_eth_stats.rx_foreign, (unsigned)pl_eth_stats.rx_not_for_us,
	       (unsigned)pl_eth_stats.rx_ignored, (unsigned)pl_eth_stats.rx_dropped_hw);
	/* preq_undersized / pdo_version are in `pl pdo`: every character here is console time
	 * (the plnet model's cycle-accurate UART: ~75 characters/s) */
	printf("oversized=%u truncated=%u preq_short=%u bad_mtyp=%u bad_service=%u "
	       "nmt_rejected=%u\n", (unsigned)c->oversized, (unsigned)c->truncated,
	       (unsigned)c->preq_short, (unsigned)c->bad_mtyp, (unsigned)c->bad_service,
	       (unsigned)c->nmt_rejected);
	printf("sdo_aborts=%u sdo_seq_errors=%u sdo_resent=%u sdo_duplicates=%u sdo_acks=%u "
	       "soc_lost=%u async_overrun=%u injected_drops=%u\n", (unsigned)c->sdo_aborts,
	       (unsigned)c->sdo_seq_errors, (unsigned)c->sdo_resent, (unsigned)c->sdo_duplicates,
	       (unsigned)c->sdo_acks, (unsigned)c->soc_lost, (unsigned)c->async_overrun,
	       (unsigned)c->injected_drops);
#ifdef CSR_PL_CN_BASE
	printf("async_late=%u async_blocked=%u rx_filtered=%u\n", (unsigned)c->async_late,
	       (unsigned)pl_cn_async_blocked_read(), (unsigned)pl_cn_rx_filtered_read());
#endif
#ifdef CSR_PL_ISO_BASE
	printf("rx_filtered=%u\n", (unsigned)pl_iso_rx_filtered_read());
#endif
}

/* Virtual Ethernet: the CN's IPv4 host, or the MN's bridge (a build with a host port). */
static int veth_show(void)
{
	if (pl.role == PL_ROLE_CN) {
		const struct veth_stats *v = &veth_cn;
		printf("rx=%u arp=%u icmp=%u udp_echo=%u etherbone=%u unreachable=%u "
		       "not_for_us=%u bad=%u unsupported=%u too_long=%u eb_refused=%u "
		       "async_overrun=%u\n", (unsigned)v->rx, (unsigned)v->arp,
		       (unsigned)v->icmp, (unsigned)v->udp_echo, (unsigned)v->etherbone,
		       (unsigned)v->unreachable, (unsigned)v->not_for_us, (unsigned)v->bad,
		       (unsigned)v->unsupported, (unsigned)v->too_long, (unsigned)v->eb_refused,
		       (unsigned)pl.cnt.async_overrun);
		return 0;
	}
#ifdef CSR_HOSTETHMAC_BASE
	if (pl.role == PL_ROLE_MN) {
		const struct veth_mn_stats *v = &veth_mn;
		uint32_t invites = 0;
		for (int i = 0; i < mn.ncns; i++)
			invites += mn.cn[i].rs_invites;
		printf("to_segment=%u to_pc=%u slots=%u rs_invites=%u filtered=%u too_long=%u "
		       "late=%u from_unknown=%u pc_busy=%u hw_dropped=%u\n",
		       (unsigned)v->to_segment, (unsigned)v->to_pc, (unsigned)mn.st.veth_slots,
		       (unsigned)invites, (unsigned)v->filtered, (unsigned)v->too_long,
		       (unsigned)v->late, (unsigned)v->from_unknown, (unsigned)v->pc_busy,
		       (unsigned)v->hw_dropped);
		return 0;
	}
#endif
	printf("error: no virtual Ethernet here (a CN, or an MN with a host port)\n");
	return SHELL_REPORTED;
}

static int status(void)
{
	static const char *roles[] = {"none", "CN", "MN"};
	printf("role: %s\nnode: %u\nstate: %s (0x%02x)\n", roles[pl.role], pl.node_id,
	       pl_state_name(pl.nmt), pl.nmt);
	counters();
	return 0;
}

static int nodes(void)
{
	for (int i = 0; i < mn.ncns; i++) {
		struct mn_cn *c = &mn.cn[i];
		printf("cn %u: state=%s step=%s iso=%u boots=%u losses=%u retries=%u fallbacks=%u "
		       "pres_ok=%u pres_miss=%u ", c->id, pl_state_name(c->nmt),
		       mn_step_name(c->step), c->in_iso, (unsigned)c->boots, (unsigned)c->losses,
		       (unsigned)c->retries, (unsigned)c->fallbacks, (unsigned)c->pres_ok,
		       (unsigned)c->pres_miss);
		if (mn.hw_soc)         /* measured by the gateware at the MN's pins */
			printf("lat_clk=%u/%u\n", (unsigned)c->lat_clk, (unsigned)c->lat_max_clk);
		else
			printf("lat_us=%u/%u/%u\n", (unsigned)c->lat_min_us,
			       (unsigned)(c->pres_ok ? c->lat_sum_us / c->pres_ok : 0),
			       (unsigned)c->lat_max_us);
	}
	return 0;
}

static int stats(void)
{
	const struct mn_stats *s = &mn.st;
	uint32_t n = s->periods ? s->periods : 1;
	printf("cycle_us=%u pres_timeout_us=%u threshold=%u response_ns=%u async_mtu=%u "
	       "async_response_us=%u\n", (unsigned)mn.cycle_us, (unsigned)mn.pres_timeout_us,
	       (unsigned)mn.threshold, (unsigned)mn.response_ns, (unsigned)mn.mtu,
	       (unsigned)mn.async_response_us);
	printf("cycles=%u overruns=%u console_missed=%u late_pres=%u unexpected=%u "
	       "uninvited=%u async_late=%u\n", (unsigned)s->cycles, (unsigned)s->overruns,
	       (unsigned)s->console_missed, (unsigned)s->late_pres, (unsigned)s->unexpected,
	       (unsigned)s->uninvited, (unsigned)s->async_late);
	printf("period_us min=%u avg=%u max=%u busy_max_us=%u\n",
	       (unsigned)(s->period_min_us == 0xFFFFFFFF ? 0 : s->period_min_us),
	       (unsigned)(s->period_sum_us / n), (unsigned)s->period_max_us,
	       (unsigned)s->busy_max_us);
#ifdef CSR_PL_ISO_BASE
	/* the gateware engine's own view, exact to the clock (20 ns) */
	uint32_t pmin = pl_iso_period_min_read(), pmax = pl_iso_period_max_read();
	printf("engine=%s soc_cycles=%u period_clk last=%u min=%u max=%u jitter_ns=%u "
	       "cycle_overrun=%u tx_conflicts=%u async_blocked=%u\n", mn.hw_soc ? "on" : "off",
	       (unsigned)pl_iso_cycles_read(), (unsigned)pl_iso_period_read(),
	       (unsigned)(pmin == 0xFFFFFFFF ? 0 : pmin), (unsigned)pmax,
	       (unsigned)(pmin == 0xFFFFFFFF || pmax < pmin ? 0 : (pmax - pmin) * 20),
	       (unsigned)pl_iso_cycle_overrun_read(), (unsigned)pl_iso_tx_conflicts_read(),
	       (unsigned)pl_iso_async_blocked_read());
#endif
	printf("boot_to_operational_us=%u\n", s->boot_done ?
	       (unsigned)pl_cycles_to_us(s->boot_done - s->boot_start) : 0);
	return 0;
}

static void motors(const uint8_t *pres)
{
	for (int m = 0; m < PL_MOTORS; m++) {
		const uint8_t *p = pres + m * PRES_MOTOR_BYTES;
		printf("motor %d: position=%d velocity=%d displacement=%d current=%d status=0x%04x\n",
		       m + 1, (int)(int32_t)rd32(p), (int)(int16_t)rd16(p + 4),
		       (int)(int16_t)rd16(p + 6), (int)(int16_t)rd16(p + 8), rd16(p + 10));
	}
}

static int need_mn(void)
{
	if (pl.role != PL_ROLE_MN) {
		printf("error: not running as MN (use 'pl mn ...')\n");
		return 1;
	}
	return 0;
}

/* A 64-bit number (decimal or 0x hex): SDO values up to a u64 mapping entry. */
static int parse_u64(const char *s, uint64_t *v)
{
	char *end;
	if (!*s || *s == '-')
		return 1;
	*v = strtoull(s, &end, 0);
	return *end != 0;
}

static void print_u64(uint64_t v)
{
	if (v >> 32)
		printf("0x%08x%08x", (unsigned)(v >> 32), (unsigned)v);
	else
		printf("%u (0x%x)", (unsigned)v, (unsigned)v);
}

static int cmd_sdo(int argc, char **argv)
{
	unsigned int node, index, sub, size = 4;
	uint64_t value = 0;
	int write = argc > 2 && !strcmp(argv[2], "write");
	if (need_mn())
		return SHELL_REPORTED;
	if (argc < 6 || shell_parse_u32(argv[3], &node) || shell_parse_u32(argv[4], &index) ||
	    shell_parse_u32(argv[5], &sub) || (write && (argc < 7 || parse_u64(argv[6], &value)))
	    || (write && argc > 7 && shell_parse_u32(argv[7], &size)) ||
	    (size != 1 && size != 2 && size != 4 && size != 8) || (size < 8 && value >> (8 * size))) {
		printf("usage: pl sdo read <node> <index> <sub> | pl sdo write <node> <index> <sub> "
		       "<value> [size 1|2|4|8, default 4]\n");
		return SHELL_REPORTED;
	}
	struct mn_cn *c = mn_find(node);
	int r = c ? mn_sdo_start(c, write, index, sub, value, size) : MN_SDO_OFFLINE;
	if (r) {
		printf(r == MN_SDO_OFFLINE ? "error: CN %u is not in the cycle\n" :
		       r == MN_SDO_CONFIGURING ? "error: CN %u is being configured (boot): try "
		       "again when it is OPERATIONAL\n" :
		       "error: an SDO transfer to CN %u is already running\n", node);
		return SHELL_REPORTED;
	}
	/* keep the cycle running while we wait; the client gives up by itself after SDO_WAIT_CYCLES */
	uint32_t cyc0 = mn.st.cycles;
	while (mn_sdo_busy(c))
		pl_poll();
	unsigned int cycles = mn.st.cycles - cyc0;   /* MN cycles the transfer took */
	if (c->sdo_result == 0xFFFFFFFF)
		printf("sdo: timeout cycles=%u\n", cycles);
	else if (c->sdo_result)
		printf("sdo: abort 0x%08x cycles=%u\n", (unsigned)c->sdo_result, cycles);
	else if (write)
		printf("sdo: ok cycles=%u\n", cycles);
	else
	{
		printf("sdo: value=");
		print_u64(c->sdo_value);
		printf(" size=%d cycles=%u\n", c->sdo_size, cycles);
	}
	return 0;
}

static int cmd_pl(int argc, char **argv)
{
	unsigned int a, b, v;
	const char *sub = argc > 1 ? argv[1] : "status";
	if (!strcmp(sub, "status"))
		return status();
	if (!strcmp(sub, "log")) {
		pl_log_dump();
		return 0;
	}
	if (!strcmp(sub, "node")) {
		if (argc < 3 || shell_parse_u32(argv[2], &a) || a < 1 || a > 239) {
			printf("usage: pl node <1..239> [basic-ethernet-timeout-us]\n");
			return SHELL_REPORTED;
		}
		cn_start(a);
		if (argc > 3 && !shell_parse_u32(argv[3], &v))
			od.basic_eth_timeout_us = v;
		return status();
	}
	if (!strcmp(sub, "mn")) {
		uint8_t cns[MN_MAX_CNS];
		int n = 0;
		unsigned int rt = PL_CN_RESPONSE_NS, mtu = PL_MTU_MAX, ar = PL_ASYNC_RESPONSE_US;
		int first = 3;
		/* options before the CN ids: -r <ns> response time, -m <bytes> AsyncMTU,
		 * -a <us> async response reserve */
		while (first + 1 < argc && argv[first][0] == '-') {
			const char *opt = argv[first], *val = argv[first + 1];
			if (!strcmp(opt, "-r")) {
				if (shell_parse_u32(val, &rt) || !rt) {
					printf("error: bad response time '%s' (ns, > 0)\n", val);
					return SHELL_REPORTED;
				}
			} else if (!strcmp(opt, "-a")) {
				if (shell_parse_u32(val, &ar) || ar > 100000) {
					printf("error: bad async response time '%s' (us, 0..100000)\n",
					       val);
					return SHELL_REPORTED;
				}
			} else if (!strcmp(opt, "-m")) {
				if (shell_parse_u32(val, &mtu) || mtu < PL_MTU_MIN || mtu > PL_MTU_MAX) {
					printf("error: bad MTU '%s' (bytes, %u..%u)\n", val,
					       PL_MTU_MIN, PL_MTU_MAX);
					return SHELL_REPORTED;
				}
			} else {
				printf("error: unknown option '%s' (-r <ns>, -m <mtu>, -a <us>)\n", opt);
				return SHELL_REPORTED;
			}
			first += 2;
		}
		if ((argc <= first && !cdc_loaded()) || argc < 3 || shell_parse_u32(argv[2], &a)) {
			printf("usage: pl mn <cycle-us> [-r <cn-response-ns>] [-m <async-mtu>] "
			       "[-a <async-response-us>] <cn-id> [cn-id ...]   (no ids: the loaded "
			       ".cdc's 0x1F81)\n");
			return SHELL_REPORTED;
		}
		if (cdc_loaded() && cdc_cycle_us() && cdc_cycle_us() != a) {
			/* the CNs' DCFs carry 0x1006: they would run another cycle than the MN */
			printf("error: cycle %u us is not the .cdc's 0x1006 (%u us)\n", a,
			       (unsigned)cdc_cycle_us());
			return SHELL_REPORTED;
		}
		for (int i = 0; argc <= first && i < cdc_node_count(); i++)
			if (cdc_node_at(i)->assignment & 1 && n < MN_MAX_CNS)
				cns[n++] = cdc_node_at(i)->id;
		for (int i = first; i < argc; i++) {
			if (shell_parse_u32(argv[i], &b) || b < 1 || b > 239 || n == MN_MAX_CNS) {
				printf("error: bad CN id '%s'\n", argv[i]);
				return SHELL_REPORTED;
			}
			cns[n++] = b;
		}
		uint32_t need = (pl_min_cycle_ns(n, rt, mtu, ar * 1000) + 999) / 1000;
		if (a < need) {
			printf("error: cycle %u us (0x1006) too short for %d CNs: needs >= %u us "
			       "(SoC %u ns + %d x (PReq %u + response %u + PRes %u ns) + SoA %u ns + "
			       "async %u ns = the larger of a %u-byte frame %u ns and an answer "
			       "%u us after the SoA + the CN's guard %u ns)\n", a, n, (unsigned)need,
			       (unsigned)pl_wire_ns(60), n,
			       (unsigned)pl_wire_ns(24 + PREQ_PAYLOAD), (unsigned)rt,
			       (unsigned)pl_wire_ns(24 + PRES_PAYLOAD), (unsigned)pl_wire_ns(60),
			       (unsigned)pl_async_slot_ns(mtu, ar * 1000), 14 + mtu,
			       (unsigned)pl_wire_ns(14 + mtu), ar, (unsigned)PL_CN_ASYNC_GUARD_NS);
			return SHELL_REPORTED;
		}
		od.cycle_len_us = a;              /* the MN's own 0x1006; written to each CN at boot */
		mn_start(a, cns, n, rt, mtu, ar);
		return status();
	}
	if (!strcmp(sub, "stop")) {
		if (pl.role == PL_ROLE_CN)
			cn_assist_off();
		pl.role = PL_ROLE_NONE;
		pl.nmt = ST_OFF;
		timer0_en_write(0);
#ifdef CSR_PL_ISO_BASE
		pl_iso_ctrl_write(0);
		mn.hw_soc = 0;
#endif
		return 0;
	}
	if (!strcmp(sub, "nodes"))
		return need_mn() ? SHELL_REPORTED : nodes();
	if (!strcmp(sub, "stats"))
		return need_mn() ? SHELL_REPORTED : stats();
	if (!strcmp(sub, "sdo"))
		return cmd_sdo(argc, argv);
#ifdef CSR_HOSTPORT_BASE
	if (!strcmp(sub, "host"))
		return need_mn() ? SHELL_REPORTED : host_show();  /* the host port's motor service (pl_host.c) */
#endif
	if (!strcmp(sub, "veth"))
		return veth_show();
	if (!strcmp(sub, "drop")) {
		if (argc != 4 || strcmp(argv[2], "sdo") || shell_parse_u32(argv[3], &a)) {
			printf("usage: pl drop sdo <n>   (drop the next n received SDO frames)\n");
			return SHELL_REPORTED;
		}
		pl.drop_sdo = a;
		return 0;
	}
	if (!strcmp(sub, "fault")) {
		if (pl.role == PL_ROLE_CN && argc == 3 && !strcmp(argv[2], "fallback")) {
			pl.fault_fallback = 1;
			return 0;
		}
		if (pl.role == PL_ROLE_CN && argc == 4 && !strcmp(argv[2], "mute") &&
		    !shell_parse_u32(argv[3], &a) && a >= 1 && a <= 1000) {
			pl.fault_mute = a;
			return 0;
		}
		printf("usage (CN): pl fault fallback   (answer the first PReq in "
		       "READY_TO_OPERATE, then reset the communication, once)\n"
		       "           pl fault mute <n 1..1000>   (firmware PRes: answer none of the next n PReqs, "
		       "staying in its NMT state)\n");
		return SHELL_REPORTED;
	}
	if (!strcmp(sub, "late")) {
		if (argc < 3 || argc > 4 || shell_parse_u32(argv[2], &a) || !a || a > 100000 ||
		    (argc == 4 && strcmp(argv[3], "raw"))) {
			printf("usage: pl late <us 1..100000> [raw]   (answer the next SoA invitation "
			       "that late; raw: without the firmware's gate check)\n");
			return SHELL_REPORTED;
		}
		pl.late_us = a;
		pl.late_raw = argc == 4;
		return 0;
	}
	if (!strcmp(sub, "preq")) {
		/* pl preq <cn> <motors 0..12>: that CN's PReq payload maps the first n motors */
		struct mn_cn *c;
		if (need_mn())
			return SHELL_REPORTED;
		unsigned int bytes = 0;
		if (argc < 4 || argc > 5 || shell_parse_u32(argv[2], &a) || !(c = mn_find(a)) ||
		    shell_parse_u32(argv[3], &b) || b > PL_MOTORS ||
		    (argc == 5 && (shell_parse_u32(argv[4], &bytes) || bytes > PREQ_PAYLOAD))) {
			printf("usage: pl preq <cn-id> <motors 0..%d> [bytes 0..%d]   (PReq payload %d "
			       "bytes per motor, zero-padded to bytes)\n", PL_MOTORS, PREQ_PAYLOAD,
			       PREQ_MOTOR_BYTES);
			return SHELL_REPORTED;
		}
		if (mn.hw_soc) {
			printf("error: the gateware engine (pl_iso) sends the full %d-byte PReq "
			       "payload\n", PREQ_PAYLOAD);
			return SHELL_REPORTED;
		}
		c->preq_motors = b;
		c->preq_bytes = bytes;
		return 0;
	}
	if (!strcmp(sub, "set")) {
		/* pl set <node> <motor|0=all> <setpoint> [mode] */
		unsigned int mode = 0;
		struct mn_cn *c;
		if (need_mn())
			return SHELL_REPORTED;
		if (argc < 5 || shell_parse_u32(argv[2], &a) || shell_parse_u32(argv[3], &b) ||
		    b > PL_MOTORS || !(c = mn_find(a)) || (argc > 5 && shell_parse_u32(argv[5], &mode))) {
			printf("usage: pl set <cn-id> <motor 1..12, 0 = all> <setpoint> [mode]\n");
			return SHELL_REPORTED;
		}
		int32_t sp = strtol(argv[4], 0, 0);
		for (int m = 0; m < PL_MOTORS; m++)
			if (!b || m + 1 == (int)b) {
				c->setpoint[m] = sp + (b ? 0 : m);   /* "all": distinct values per motor */
				c->mode[m] = mode;
			}
		return 0;
	}
	if (!strcmp(sub, "motors")) {
		if (pl.role == PL_ROLE_MN) {
			struct mn_cn *c;
			if (argc < 3 || shell_parse_u32(argv[2], &a) || !(c = mn_find(a))) {
				printf("usage: pl motors <cn-id>\n");
				return SHELL_REPORTED;
			}
#ifdef CSR_PL_ISO_BASE
			if (mn.hw_soc)
				mn_iso_feedback(c - mn.cn);
#endif
			motors(c->pres);
			return 0;
		}
		for (int m = 0; m < PL_MOTORS; m++)
			printf("motor %d: setpoint=%d mode=%u position=%d\n", m + 1,
			       (int)od.motor[m].setpoint, od.motor[m].mode, (int)od.motor[m].position);
		return 0;
	}
	if (!strcmp(sub, "od")) {
		uint64_t val;
		int size;
		if (argc == 2) {
			od_list();        /* every entry: the XDD test compares it with the XDD */
			return 0;
		}
		if (argc < 4 || shell_parse_u32(argv[2], &a) || shell_parse_u32(argv[3], &b)) {
			printf("usage: pl od [<index> <sub>]\n");
			return SHELL_REPORTED;
		}
		if (pl.role == PL_ROLE_CN)
			cn_refresh_object(a, b);
		uint32_t ab = od_read(a, b, &val, &size);
		if (ab) {
			printf("abort 0x%08x\n", (unsigned)ab);
		} else {
			printf("0x%04x/%u = ", a, b);
			print_u64(val);
			printf("\n");
		}
		return 0;
	}
	if (!strcmp(sub, "cdc")) {
		/* pl cdc clear | hex <bytes> | done | show: load the MN's concise configuration
		 * (software/powerlink/cdc.py --console writes these lines) */
		char err[64];
		const char *op = argc > 2 ? argv[2] : "show";
		if (!strcmp(op, "clear") && argc == 3) {
			cdc_clear();
		} else if (!strcmp(op, "hex") && argc == 4) {
			if (cdc_append_hex(argv[3])) {
				printf("error: cdc: not hex bytes, or beyond its 4096 bytes\n");
				return SHELL_REPORTED;
			}
		} else if (!strcmp(op, "done") && argc == 3) {
			if (cdc_finish(err, sizeof(err))) {
				printf("error: cdc: %s\n", err);
				return SHELL_REPORTED;
			}
			cdc_show();
		} else if (!strcmp(op, "show") && argc <= 3) {
			cdc_show();
		} else {
			printf("usage: pl cdc clear | hex <hex bytes> | done | show\n");
			return SHELL_REPORTED;
		}
		return 0;
	}
	if (!strcmp(sub, "pdo")) {
		pdo_show();
		return 0;
	}
	printf("error: unknown 'pl %s'\n", sub);
	return SHELL_REPORTED;
}
SHELL_COMMAND(pl, "POWERLINK: status|node <id>|mn <cycle-us> <cns..>|stop|nodes|stats|log|"
	      "set|preq|motors|sdo|drop|late|fault|od|pdo|cdc|host|veth", cmd_pl);
#endif
