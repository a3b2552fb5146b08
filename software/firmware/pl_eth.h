/* Raw Ethernet frames through the LiteEth MAC's wishbone slot buffers. */
#ifndef PL_ETH_H
#define PL_ETH_H
#include <stdint.h>

struct pl_eth_stats {
	uint32_t rx, tx, rx_foreign, rx_not_for_us, rx_dropped_hw, tx_busy, rx_ignored;
};
extern struct pl_eth_stats pl_eth_stats;
/* One bit per MessageType: frames of those types are dropped by pl_eth_recv after reading
 * only their header (e.g. a CN does not need the other CNs' PRes). */
extern uint8_t pl_eth_ignore;
extern uint8_t pl_mac[6];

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
