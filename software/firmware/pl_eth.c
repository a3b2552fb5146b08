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

#define SLOT(n) ((volatile uint8_t *)(ETHMAC_BASE + ETHMAC_SLOT_SIZE * (n)))

const uint8_t PL_MAC_SOC[6]  = {0x01, 0x11, 0x1E, 0x00, 0x00, 0x01};
const uint8_t PL_MAC_PRES[6] = {0x01, 0x11, 0x1E, 0x00, 0x00, 0x02};
const uint8_t PL_MAC_SOA[6]  = {0x01, 0x11, 0x1E, 0x00, 0x00, 0x03};
const uint8_t PL_MAC_ASND[6] = {0x01, 0x11, 0x1E, 0x00, 0x00, 0x04};

struct pl_eth_stats pl_eth_stats;
uint8_t pl_mac[6];
static unsigned int txslot;
static uint32_t hw_errors0;

void pl_eth_init(const uint8_t mac[6])
{
	memcpy(pl_mac, mac, 6);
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
		volatile uint8_t *src = SLOT(slot);
		for (int i = 0; i < n; i++)
			buf[i] = src[i];
		ethmac_sram_writer_ev_pending_write(1);
		pl_eth_stats.rx_dropped_hw = ethmac_sram_writer_errors_read() - hw_errors0;
		pl_eth_stats.rx++;
		if (n < 14 || ((buf[12] << 8) | buf[13]) != PL_ETHERTYPE) {
			pl_eth_stats.rx_foreign++;      /* not POWERLINK: ignored, not an error */
			continue;
		}
		if (!for_us(buf)) {
			pl_eth_stats.rx_not_for_us++;
			continue;
		}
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
	volatile uint8_t *dst = SLOT(ETHMAC_RX_SLOTS + txslot);
	for (int i = 0; i < len; i++)
		dst[i] = frame[i];
	for (int i = len; i < PL_MIN_FRAME; i++)
		dst[i] = 0;
	if (len < PL_MIN_FRAME)
		len = PL_MIN_FRAME;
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
