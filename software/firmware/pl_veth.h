/* Virtual Ethernet (DS 301's legacy Ethernet in the asynchronous phase; docs/host.md).
 *
 * CN: ordinary Ethernet frames for its MAC (or broadcast) are answered by a minimal IPv4 host
 * (veth_answer: ARP, ICMP echo, UDP echo on port 7, Etherbone reads on 1234, ICMP unreachable
 * for anything else); the
 * answer waits in the CN's async queue until the MN invites it (RS in its PRes).
 * MN with a host port: a bridge between the host port (LiteEth's MAC beside its UDP/IP core,
 * frames not for the MN's own MAC) and the POWERLINK segment, one frame per async slot. */
#ifndef PL_VETH_H
#define PL_VETH_H
#include <stdint.h>

#define VETH_ECHO_PORT 7        /* RFC 862 */
#define VETH_ETHERBONE_PORT 1234 /* LiteX's litex_server --udp / CommUDP default */

/* What the CN's IPv4 host did with the frames it was given (console `pl veth`). */
struct veth_stats {
	uint32_t rx;            /* frames given to veth_answer */
	uint32_t arp, icmp, udp_echo, unreachable;   /* answered */
	uint32_t not_for_us;    /* another IPv4 address (ARP or IP), IP broadcast */
	uint32_t bad;           /* broken header, length or checksum */
	uint32_t unsupported;   /* other EtherType, ARP operation, ICMP type, IP fragment */
	uint32_t too_long;      /* the answer would be longer than max: not sent */
	uint32_t etherbone;     /* Etherbone probes and read packets answered */
	uint32_t eb_refused;    /* Etherbone writes, or reads the bus hook refused: no answer */
};

/* Etherbone reads go through this hook (0: *value read, -1: refused); without one, UDP 1234
 * is a closed port like any other. Writes are always refused: a PC moves a motor only through
 * the MN's motor service and its watchdog, never by a register write to a CN. */
typedef int (*veth_read_fn)(uint32_t addr, uint32_t *value);
extern veth_read_fn veth_bus_read;

/* IPv4 address of CN node_id: 192.168.100.<node_id> (DS 301's default, in IdentResponse). */
void veth_cn_ip(uint8_t node_id, uint8_t ip[4]);

/* The answer to frame f (len bytes, Ethernet header on) for the host mac/ip, written to out
 * (at most max bytes, unpadded); returns its length, or 0 when there is none (counted in
 * st under the reason). Pure: compiled for the host by tests/powerlink/test_veth.py. */
int veth_answer(const uint8_t *f, int len, const uint8_t mac[6], const uint8_t ip[4],
		uint8_t *out, int max, struct veth_stats *st);

#ifndef VETH_ONLY
/* CN: hands one received non-POWERLINK frame to the IPv4 host (pl_cn.c queues the answer). */
extern struct veth_stats veth_cn;

/* MN bridge (a build with a host port): what went where (console `pl veth`). */
struct veth_mn_stats {
	uint32_t to_segment;    /* PC frames sent in the MN's async slot */
	uint32_t to_pc;         /* CN frames sent to the host port */
	uint32_t filtered;      /* PC frames for neither broadcast nor a CN's MAC: dropped */
	uint32_t too_long;      /* PC frames longer than the async slot's MTU: dropped */
	uint32_t late;          /* PC frames that found no slot in VETH_TRIES cycles: dropped */
	uint32_t from_unknown;  /* segment frames not from a booted CN: dropped */
	uint32_t pc_busy;       /* segment frames dropped: the host port's TX was busy */
	uint32_t hw_dropped;    /* PC frames LiteEth dropped: both RX slots full (the throttle) */
};
extern struct veth_mn_stats veth_mn;
/* Is a PC frame staged for the MN's next async slot? Stages one first if one waits. */
int veth_mn_ready(void);
int veth_mn_staged_len(void);
void veth_mn_send(void);        /* the staged frame onto the segment (after the SoA) */
void veth_mn_not_sent(void);    /* its slot was lost (firmware late): retried, then dropped */
/* A non-POWERLINK frame from the segment: to the PC if a booted CN sent it. */
void veth_mn_from_segment(const uint8_t *f, int len);
#endif
#endif
