/* Raw Ethernet frames through the LiteEth MAC's wishbone slot buffers. */
#ifndef PL_ETH_H
#define PL_ETH_H
#include <stdint.h>

struct pl_eth_stats {
	uint32_t rx, tx, rx_foreign, rx_not_for_us, rx_dropped_hw, tx_busy, rx_ignored;
	uint32_t rx_veth;     /* non-POWERLINK frames given to pl_eth_foreign */
};
extern struct pl_eth_stats pl_eth_stats;
/* One bit per MessageType: frames of those types are dropped by pl_eth_recv after reading
 * only their header (e.g. a CN does not need the other CNs' PRes). */
extern uint8_t pl_eth_ignore;
extern uint8_t pl_mac[6];
/* Virtual Ethernet: a non-POWERLINK frame for us (broadcast included; any destination with
 * pl_eth_promisc) goes whole to this handler instead of being dropped as rx_foreign. */
extern void (*pl_eth_foreign)(const uint8_t *f, int len);
extern uint8_t pl_eth_promisc;
/* 32-bit word copies from / to a LiteEth slot at address slot (bytes i..n-1 / 0..n-1). */
void pl_slot_read(uint8_t *dst, uintptr_t slot, int i, int n);
void pl_slot_write(uintptr_t slot, const uint8_t *src, int n);

void pl_eth_init(const uint8_t mac[6]);
/* Next received frame copied to buf (returns its length) or 0 when none is pending. */
int pl_eth_recv(uint8_t *buf, int max);
/* Sends len bytes (padded to the 60-byte minimum); returns 0, or -1 if the MAC stayed busy. */
int pl_eth_send(const uint8_t *frame, int len);
/* Fills dst MAC, own src MAC, EtherType 0x88AB and the EPL header; returns the frame pointer. */
void pl_eth_header(uint8_t *f, const uint8_t dst[6], uint8_t mtyp, uint8_t dst_node,
		   uint8_t src_node);

extern const uint8_t PL_MAC_SOC[6], PL_MAC_PRES[6], PL_MAC_SOA[6], PL_MAC_ASND[6];
#endif
