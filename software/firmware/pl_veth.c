/* Virtual Ethernet: the CN's minimal IPv4 host (veth_answer, pure: also compiled for the
 * host's tests with -DVETH_ONLY) and the MN's bridge between its host port and the segment.
 *
 * Why so little IP on the CN: its firmware answers PReqs and SDO in a polled loop; an answer
 * is built once per received frame and then waits in the async queue for an invitation, so
 * the cost is a header check and one copy. RFC 792/826/862/1122 behaviour: ARP replies for
 * its own address, echo replies, UDP echo, and ICMP destination unreachable (protocol / port)
 * for datagrams it has no service for, so a PC's program sees "refused" instead of silence. */
#include <string.h>

#include "pl_veth.h"

static uint16_t be16(const uint8_t *p) { return p[0] << 8 | p[1]; }
static uint32_t be32(const uint8_t *p) { return (uint32_t)be16(p) << 16 | be16(p + 2); }
static void put16(uint8_t *p, uint16_t v) { p[0] = v >> 8; p[1] = v; }
static void put32(uint8_t *p, uint32_t v) { put16(p, v >> 16); put16(p + 2, v); }

veth_read_fn veth_bus_read;

/* RFC 1071 ones' complement sum of n bytes, folded (not inverted) */
static uint32_t sum16(const uint8_t *p, int n, uint32_t s)
{
	for (; n > 1; p += 2, n -= 2)
		s += be16(p);
	if (n)
		s += p[0] << 8;
	return s;
}

static uint16_t fold(uint32_t s)
{
	while (s >> 16)
		s = (s & 0xFFFF) + (s >> 16);
	return s;
}

/* UDP checksum over the pseudo header (src, dst, proto 17, length) and the datagram */
static uint16_t udp_sum(const uint8_t *src, const uint8_t *dst, const uint8_t *u, int n)
{
	uint32_t s = sum16(src, 4, 0);
	s = sum16(dst, 4, s);
	s += 17 + n;
	return fold(sum16(u, n, s));
}

void veth_cn_ip(uint8_t node_id, uint8_t ip[4])
{
	ip[0] = 192; ip[1] = 168; ip[2] = 100; ip[3] = node_id;
}

/* Ethernet + IPv4 header (20 bytes, no options) of an answer to the IP packet at ipin */
static uint8_t *ip_answer(uint8_t *out, const uint8_t *f, const uint8_t mac[6],
			  const uint8_t ip[4], uint8_t proto, int payload)
{
	const uint8_t *ipin = f + 14;
	memcpy(out, f + 6, 6);
	memcpy(out + 6, mac, 6);
	put16(out + 12, 0x0800);
	uint8_t *h = out + 14;
	memset(h, 0, 20);
	h[0] = 0x45;
	put16(h + 2, 20 + payload);
	memcpy(h + 4, ipin + 4, 2);          /* identification: the request's */
	h[8] = 64;                           /* TTL */
	h[9] = proto;
	memcpy(h + 12, ip, 4);
	memcpy(h + 16, ipin + 12, 4);        /* to the sender */
	put16(h + 10, ~fold(sum16(h, 20, 0)));
	return h + 20;
}

/* ICMP destination unreachable (type 3, code) with the offending header + 8 bytes */
static int unreachable(const uint8_t *f, int hl, int tot, const uint8_t mac[6],
		       const uint8_t ip[4], uint8_t code, uint8_t *out, int max,
		       struct veth_stats *st)
{
	int quote = hl + (tot - hl < 8 ? tot - hl : 8);
	if (14 + 20 + 8 + quote > max) {
		st->too_long++;
		return 0;
	}
	uint8_t *m = ip_answer(out, f, mac, ip, 1, 8 + quote);
	memset(m, 0, 8);
	m[0] = 3;
	m[1] = code;
	memcpy(m + 8, f + 14, quote);
	put16(m + 2, ~fold(sum16(m, 8 + quote, 0)));
	st->unreachable++;
	return 14 + 20 + 8 + quote;
}

/* Etherbone (the protocol of LiteX's LiteEthEtherbone; 32-bit addresses and data, both big-
 * endian): the n-byte packet e -> its answer in r (at most room bytes); returns the answer's
 * length or -1 (counted). A probe is answered with its probe-reply flag; each read record
 * with a write record of the values to its return address, as LiteEth's own core does. */
#define EB_MAGIC 0x4e6f
static int etherbone(const uint8_t *e, int n, uint8_t *r, int room, struct veth_stats *st)
{
	if (n < 8 || be16(e) != EB_MAGIC || e[2] >> 4 != 1 || e[3] != 0x44) {
		st->bad++;                   /* not version 1 with 32-bit addresses and data */
		return -1;
	}
	if (n > room) {
		st->too_long++;
		return -1;
	}
	memset(r, 0, 8);
	put16(r, EB_MAGIC);
	r[3] = 0x44;
	if (e[2] & 1) {                      /* probe: the same packet back, probe reply set */
		memcpy(r + 8, e + 8, n - 8);
		r[2] = 0x12;
		st->etherbone++;
		return n;
	}
	r[2] = 0x10;
	int o = 8, w = 8;
	while (o + 4 <= n) {
		const uint8_t *h = e + o;
		int wc = h[2], rc = h[3];
		if (wc) {
			st->eb_refused++;
			return -1;
		}
		if (!rc) {                   /* an empty record (padding) */
			o += 4;
			continue;
		}
		if (o + 4 + 4 * (rc + 1) > n) {
			st->bad++;
			return -1;
		}
		if (w + 8 + 4 * rc > room) {
			st->too_long++;
			return -1;
		}
		uint8_t *a = r + w;
		a[0] = 0;
		a[1] = h[1];                 /* byte enable */
		a[2] = rc;                   /* as many writes as there were reads */
		a[3] = 0;
		memcpy(a + 4, h + 4, 4);     /* to the read's return address */
		for (int k = 0; k < rc; k++) {
			uint32_t v;
			if (!veth_bus_read || veth_bus_read(be32(h + 8 + 4 * k), &v)) {
				st->eb_refused++;
				return -1;
			}
			put32(a + 8 + 4 * k, v);
		}
		o += 4 + 4 * (rc + 1);
		w += 8 + 4 * rc;
	}
	st->etherbone++;
	return w;
}

static int arp(const uint8_t *f, int len, const uint8_t mac[6], const uint8_t ip[4],
	       uint8_t *out, int max, struct veth_stats *st)
{
	const uint8_t *a = f + 14;
	if (len < 42 || be16(a) != 1 || be16(a + 2) != 0x0800 || a[4] != 6 || a[5] != 4) {
		st->bad++;
		return 0;
	}
	if (be16(a + 6) != 1) {              /* only requests are answered */
		st->unsupported++;
		return 0;
	}
	if (memcmp(a + 24, ip, 4)) {
		st->not_for_us++;
		return 0;
	}
	if (max < 42) {
		st->too_long++;
		return 0;
	}
	memcpy(out, a + 8, 6);               /* to the sender's hardware address */
	memcpy(out + 6, mac, 6);
	put16(out + 12, 0x0806);
	uint8_t *r = out + 14;
	memcpy(r, a, 6);                     /* htype, ptype, hlen, plen */
	put16(r + 6, 2);
	memcpy(r + 8, mac, 6);
	memcpy(r + 14, ip, 4);
	memcpy(r + 18, a + 8, 10);           /* target: the sender's MAC and IP */
	st->arp++;
	return 42;
}

static int ipv4(const uint8_t *f, int len, const uint8_t mac[6], const uint8_t ip[4],
		uint8_t *out, int max, struct veth_stats *st)
{
	const uint8_t *h = f + 14;
	int hl = (h[0] & 15) * 4;
	if (len < 34 || h[0] >> 4 != 4 || hl < 20 || 14 + hl > len ||
	    fold(sum16(h, hl, 0)) != 0xFFFF) {
		st->bad++;
		return 0;
	}
	int tot = be16(h + 2);
	if (tot < hl || 14 + tot > len) {    /* a frame may be padded, never short */
		st->bad++;
		return 0;
	}
	if (memcmp(h + 16, ip, 4)) {
		st->not_for_us++;
		return 0;
	}
	if (be16(h + 6) & 0x3FFF) {          /* MF or a fragment offset: no reassembly */
		st->unsupported++;
		return 0;
	}
	const uint8_t *p = h + hl;
	int n = tot - hl;
	if (h[9] == 1) {
		if (n < 8 || fold(sum16(p, n, 0)) != 0xFFFF) {
			st->bad++;
			return 0;
		}
		if (p[0] != 8 || p[1] != 0) {    /* echo request only */
			st->unsupported++;
			return 0;
		}
		if (14 + 20 + n > max) {
			st->too_long++;
			return 0;
		}
		uint8_t *m = ip_answer(out, f, mac, ip, 1, n);
		memcpy(m, p, n);
		m[0] = 0;                    /* echo reply, identifier/sequence/data kept */
		m[2] = m[3] = 0;
		put16(m + 2, ~fold(sum16(m, n, 0)));
		st->icmp++;
		return 14 + 20 + n;
	}
	if (h[9] == 17) {
		int ulen = n >= 8 ? be16(p + 4) : 0;
		if (n < 8 || ulen < 8 || ulen > n ||
		    (be16(p + 6) && udp_sum(h + 12, h + 16, p, ulen) != 0xFFFF)) {
			st->bad++;
			return 0;
		}
		int dport = be16(p + 2), room = max - 14 - 20 - 8, m;
		uint8_t *u = out + 14 + 20;      /* the answer's UDP header (ip_answer: no options) */
		if (dport == VETH_ECHO_PORT) {
			m = ulen - 8;
			if (m > room) {
				st->too_long++;
				return 0;
			}
			memcpy(u + 8, p + 8, m);
			st->udp_echo++;
		} else if (dport == VETH_ETHERBONE_PORT && veth_bus_read) {
			m = etherbone(p + 8, ulen - 8, u + 8, room, st);
			if (m < 0)
				return 0;
		} else {
			return unreachable(f, hl, tot, mac, ip, 3, out, max, st);
		}
		ip_answer(out, f, mac, ip, 17, 8 + m);
		put16(u, dport);                 /* ports swapped */
		memcpy(u + 2, p, 2);
		put16(u + 4, 8 + m);
		u[6] = u[7] = 0;
		uint16_t c = ~udp_sum(ip, h + 12, u, 8 + m);
		put16(u + 6, c ? c : 0xFFFF);    /* 0 means "no checksum" in IPv4 UDP */
		return 14 + 20 + 8 + m;
	}
	return unreachable(f, hl, tot, mac, ip, 2, out, max, st);   /* protocol unreachable */
}

int veth_answer(const uint8_t *f, int len, const uint8_t mac[6], const uint8_t ip[4],
		uint8_t *out, int max, struct veth_stats *st)
{
	st->rx++;
	if (len < 14) {
		st->bad++;
		return 0;
	}
	switch (be16(f + 12)) {
	case 0x0806: return arp(f, len, mac, ip, out, max, st);
	case 0x0800: return ipv4(f, len, mac, ip, out, max, st);
	}
	st->unsupported++;                   /* IPv6 and the rest: not this host's */
	return 0;
}
