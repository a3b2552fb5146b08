/* The MN's virtual Ethernet bridge (pl_veth.h): host port <-> POWERLINK segment.
 *
 * PC -> segment: LiteEth's hybrid MAC on the host port gives the CPU every frame that is not
 * for the MN's own MAC (soc/hostport.py). They wait in its two RX slots - a flood finds them
 * full and LiteEth drops and counts it (hw_dropped): the throttle costs the firmware nothing.
 * One frame for broadcast or a booted CN's MAC is staged per async slot the MN gives itself
 * (pl_mn.c plan_async: every other slot while the CNs need them) and sent right after that
 * SoA, so it never meets the isochronous phase; anything else is dropped and counted.
 * Segment -> PC: an ordinary frame from a booted CN (it sent it when a SoA invited it) goes to
 * the host port at once. */
#include <generated/csr.h>
#if defined(CSR_ETHMAC_BASE) && defined(CSR_HOSTETHMAC_BASE)
#include <string.h>
#include <generated/mem.h>
#include <generated/soc.h>

#include "pl.h"
#include "pl_eth.h"
#include "pl_mn.h"
#include "pl_veth.h"

#define HSLOT(n) (HOSTETHMAC_BASE + HOSTETHMAC_SLOT_SIZE * (n))
#define VETH_TRIES 4       /* async slots a staged frame may miss (firmware late) */

struct veth_mn_stats veth_mn;
static uint8_t staged[PL_MAX_FRAME];
static int staged_len, tries;
static unsigned int htx;

static int booted_cn(const uint8_t *mac)
{
	for (int i = 0; i < mn.ncns; i++)
		if (mn.cn[i].step > CN_IDENT && mn.cn[i].step != CN_REFUSED &&
		    !memcmp(mn.cn[i].mac, mac, 6))
			return 1;
	return 0;
}

static int broadcast(const uint8_t *mac)
{
	static const uint8_t all[6] = {0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF};
	return !memcmp(mac, all, 6);
}

int veth_mn_ready(void)
{
	/* at most one look per RX slot: a flood must not keep the firmware here */
	for (int k = 0; k < HOSTETHMAC_RX_SLOTS && !staged_len; k++) {
		if (!(hostethmac_sram_writer_ev_pending_read() & 1))
			break;
		uintptr_t slot = HSLOT(hostethmac_sram_writer_slot_read());
		int len = hostethmac_sram_writer_length_read();
		uint8_t dst[8];
		pl_slot_read(dst, slot, 0, sizeof(dst));
		if (len > 14 + (int)mn.mtu || len > PL_MAX_FRAME) {
			veth_mn.too_long++;   /* it would not fit the async slot planned */
		} else if (len < 14 || !(broadcast(dst) || booted_cn(dst))) {
			veth_mn.filtered++;   /* e.g. the PC's IPv6 multicast chatter */
		} else {
			pl_slot_read(staged, slot, 0, len);
			staged_len = len;
			tries = 0;
		}
		hostethmac_sram_writer_ev_pending_write(1);
	}
	veth_mn.hw_dropped = hostethmac_sram_writer_errors_read();
	return staged_len != 0;
}

int veth_mn_staged_len(void) { return staged_len; }

void veth_mn_send(void)
{
	if (!staged_len)
		return;
	if (!pl_eth_send(staged, staged_len))
		veth_mn.to_segment++;
	staged_len = 0;
}

void veth_mn_not_sent(void)
{
	if (staged_len && ++tries >= VETH_TRIES) {
		veth_mn.late++;
		staged_len = 0;
	}
}

void veth_mn_from_segment(const uint8_t *f, int len)
{
	if (!booted_cn(f + 6)) {
		veth_mn.from_unknown++;
		return;
	}
	if (!hostethmac_sram_reader_ready_read()) {
		veth_mn.pc_busy++;    /* never waited for: the MN's loop is the cycle's */
		return;
	}
	pl_slot_write(HSLOT(HOSTETHMAC_RX_SLOTS + htx), f, len);
	hostethmac_sram_reader_slot_write(htx);
	hostethmac_sram_reader_length_write(len);
	hostethmac_sram_reader_start_write(1);
	htx = (htx + 1) % HOSTETHMAC_TX_SLOTS;
	veth_mn.to_pc++;
}
#endif
