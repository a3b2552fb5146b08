/* Raw frame I/O on LiteEth's SRAM slots (no CRC in the sim PHY model; the RMII PHY's MAC adds
 * and checks it in gateware). Polled, no interrupts: the POWERLINK loop is run from main(). */
#include <generated/csr.h>
#ifdef CSR_ETHMAC_BASE
#include <string.h>
#include <generated/mem.h>
#include <generated/soc.h>
#include <system.h>

#include "pl_defs.h"
#include "pl_eth.h"

#define SLOT(n) (ETHMAC_BASE + ETHMAC_SLOT_SIZE * (n))

/* Word copies: each access to the slots is a bus transaction, so 32-bit accesses move a
 * frame ~4x faster than bytes (the MN handles a PRes per CN per cycle). The slots hold the
 * frame bytes in memory order and the CPU is little-endian, so a word is 4 frame bytes. */
void pl_slot_read(uint8_t *dst, uintptr_t slot, int i, int n)
{
	volatile uint32_t *w = (volatile uint32_t *)slot;
	for (; i + 4 <= n; i += 4) {
		uint32_t v = w[i / 4];
		dst[i] = v;
		dst[i + 1] = v >> 8;
		dst[i + 2] = v >> 16;
		dst[i + 3] = v >> 24;
	}
	volatile uint8_t *b = (volatile uint8_t *)slot;
	for (; i < n; i++)
		dst[i] = b[i];
}

void pl_slot_write(uintptr_t slot, const uint8_t *src, int n)
{
	volatile uint32_t *w = (volatile uint32_t *)slot;
	int i = 0;
	for (; i + 4 <= n; i += 4)
		w[i / 4] = src[i] | src[i + 1] << 8 | src[i + 2] << 16 | (uint32_t)src[i + 3] << 24;
	volatile uint8_t *b = (volatile uint8_t *)slot;
	for (; i < n; i++)
		b[i] = src[i];
}

const uint8_t PL_MAC_SOC[6]  = {0x01, 0x11, 0x1E, 0x00, 0x00, 0x01};
const uint8_t PL_MAC_PRES[6] = {0x01, 0x11, 0x1E, 0x00, 0x00, 0x02};
const uint8_t PL_MAC_SOA[6]  = {0x01, 0x11, 0x1E, 0x00, 0x00, 0x03};
const uint8_t PL_MAC_ASND[6] = {0x01, 0x11, 0x1E, 0x00, 0x00, 0x04};

struct pl_eth_stats pl_eth_stats;
uint8_t pl_eth_ignore;
void (*pl_eth_foreign)(const uint8_t *f, int len);
uint8_t pl_eth_promisc;
uint8_t pl_mac[6];
static unsigned int txslot;
static uint32_t hw_errors0;

void pl_eth_init(const uint8_t mac[6])
{
	memcpy(pl_mac, mac, 6);
	pl_eth_foreign = 0;                /* the role that starts sets its own */
	pl_eth_promisc = 0;
	/* drop whatever arrived before we started (e.g. IPv6 chatter of the host side) */
	while (ethmac_sram_writer_ev_pending_read() & 1)
		ethmac_sram_writer_ev_pending_write(1);
	ethmac_sram_reader_ev_pending_write(1);
	hw_errors0 = ethmac_sram_writer_errors_read();
	txslot = 0;
}

static int for_us(const uint8_t *f)
{
	if (!memcmp(f, pl_mac, 6))
		return 1;
	if (f[0] == 0xFF && f[1] == 0xFF && f[2] == 0xFF && f[3] == 0xFF)
		return 1;
	/* the four POWERLINK multicast groups 01:11:1E:00:00:01..04 */
	return !memcmp(f, PL_MAC_SOC, 5) && f[5] >= 1 && f[5] <= 4;
}

int pl_eth_recv(uint8_t *buf, int max)
{
	for (;;) {
		if (!(ethmac_sram_writer_ev_pending_read() & 1))
			return 0;
		unsigned int slot = ethmac_sram_writer_slot_read();
		int len = ethmac_sram_writer_length_read();
		int n = len < max ? len : max;
		/* the header first: on a hub every node gets every frame (the other CNs' PReqs and
		 * PRes, ...), and copying those whole would cost more time than a cycle has */
		int head = n < 16 ? n : 16;
		pl_slot_read(buf, SLOT(slot), 0, head);
		pl_eth_stats.rx++;
		int drop = 0;
		int foreign = n < 14 || ((buf[12] << 8) | buf[13]) != PL_ETHERTYPE;
		if (foreign && n >= 14 && pl_eth_foreign && (pl_eth_promisc || for_us(buf))) {
			/* virtual Ethernet (pl_veth.h): the role's handler takes the whole frame */
			pl_slot_read(buf, SLOT(slot), head, n);
			ethmac_sram_writer_ev_pending_write(1);
			pl_eth_stats.rx_veth++;
			pl_eth_foreign(buf, n);
			continue;
		}
		if (foreign) {
			pl_eth_stats.rx_foreign++;      /* not POWERLINK: ignored, not an error */
			drop = 1;
		} else if (!for_us(buf)) {
			pl_eth_stats.rx_not_for_us++;
			drop = 1;
		} else if (n > PL_O_MTYP && buf[PL_O_MTYP] < 8 && (pl_eth_ignore >> buf[PL_O_MTYP]) & 1) {
			pl_eth_stats.rx_ignored++;      /* a message type this role does not use */
			drop = 1;
		}
		if (!drop && n > head)
			pl_slot_read(buf, SLOT(slot), head, n);
		ethmac_sram_writer_ev_pending_write(1);
		pl_eth_stats.rx_dropped_hw = ethmac_sram_writer_errors_read() - hw_errors0;
		if (drop)
			continue;
		/* a frame longer than our buffer is reported with its true length (oversized) */
		return len;
	}
}

int pl_eth_send(const uint8_t *frame, int len)
{
	int wait = 0;
	while (!ethmac_sram_reader_ready_read()) {
		if (++wait > 100000) {
			pl_eth_stats.tx_busy++;
			return -1;
		}
	}
	if (len < PL_MIN_FRAME) {
		static uint8_t padded[PL_MIN_FRAME];
		memset(padded, 0, sizeof(padded));
		memcpy(padded, frame, len);
		frame = padded;
		len = PL_MIN_FRAME;
	}
	pl_slot_write(SLOT(ETHMAC_RX_SLOTS + txslot), frame, len);
	ethmac_sram_reader_slot_write(txslot);
	ethmac_sram_reader_length_write(len);
	ethmac_sram_reader_start_write(1);
	txslot = (txslot + 1) % ETHMAC_TX_SLOTS;
	pl_eth_stats.tx++;
	return 0;
}

void pl_eth_header(uint8_t *f, const uint8_t dst[6], uint8_t mtyp, uint8_t dst_node,
		   uint8_t src_node)
{
	memcpy(f, dst, 6);
	memcpy(f + 6, pl_mac, 6);
	f[12] = PL_ETHERTYPE >> 8;
	f[13] = PL_ETHERTYPE & 0xFF;
	f[PL_O_MTYP] = mtyp;
	f[PL_O_DST] = dst_node;
	f[PL_O_SRC] = src_node;
}
#endif
