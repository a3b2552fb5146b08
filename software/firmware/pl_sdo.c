/* SDO over ASnd, server side (CN): sequence layer (init handshake, sequence numbers) and the
 * command layer's expedited WriteByIndex / ReadByIndex on the object dictionary.
 * One connection at a time (the MN's); a new InitReq replaces it. */
#include <generated/csr.h>
#ifdef CSR_ETHMAC_BASE
#include <string.h>

#include "od.h"
#include "pl.h"
#include "pl_eth.h"

enum { SRV_CLOSED, SRV_INIT_ACKED, SRV_VALID };
static int srv_state;
static uint8_t my_snr, peer_snr, peer_node;
/* The last answer: a request that arrives again with the same sequence number means this
 * answer was lost on the way, so it is sent again instead of executing the request twice. */
static uint8_t last[64];
static int last_len;

void sdo_server_reset(void)
{
	srv_state = SRV_CLOSED;
	my_snr = 0;
	peer_snr = 0;
	last_len = 0;
}

static int reply_header(const uint8_t *f, uint8_t *out, uint8_t rcon, uint8_t scon)
{
	memset(out, 0, 60);
	pl_eth_header(out, PL_MAC_ASND, MT_ASND, f[PL_O_SRC], pl.node_id);
	out[17] = SV_SDO;
	out[SDO_O_RSEQ] = (peer_snr << 2) | rcon;
	out[SDO_O_SSEQ] = (my_snr << 2) | scon;
	return 22;   /* sequence layer only */
}

/* Command layer: returns the reply length. */
static int command(const uint8_t *f, int len, uint8_t *out)
{
	uint8_t cmd = f[SDO_O_CMD];
	uint16_t seg = rd16(f + SDO_O_SEGSZ);
	uint32_t abort = 0;
	uint64_t value = 0;
	int size = 0;
	my_snr = (my_snr + 1) & 0x3F;
	int n = reply_header(f, out, CON_VALID, CON_VALID);
	out[SDO_O_TID] = f[SDO_O_TID];
	out[SDO_O_FLAGS] = SDO_FL_RESPONSE;
	out[SDO_O_CMD] = cmd;
	if (f[SDO_O_FLAGS] & 0x30) {
		abort = ABORT_UNKNOWN_CMD;            /* segmented transfers are not supported */
	} else if (seg < 4 || SDO_O_DATA + seg > len) {
		abort = ABORT_LENGTH;
	} else {
		uint16_t index = rd16(f + SDO_O_DATA);
		uint8_t sub = f[SDO_O_DATA + 2];
		if (cmd == SDO_READ_BY_INDEX) {
			cn_refresh_object(index, sub);
			abort = od_read(index, sub, &value, &size);
		} else if (cmd == SDO_WRITE_BY_INDEX) {
			int dsize = seg - 4;
			if (dsize != 1 && dsize != 2 && dsize != 4 && dsize != 8) {
				abort = ABORT_LENGTH;
			} else {
				for (int i = dsize - 1; i >= 0; i--)
					value = value << 8 | f[34 + i];
				abort = od_write(index, sub, value, dsize);
			}
		} else {
			abort = ABORT_UNKNOWN_CMD;
		}
		if (abort)
			pl_log("sdo %s 0x%04x/%u aborted 0x%08x", cmd == SDO_READ_BY_INDEX ? "read" :
			       "write", index, sub, (unsigned)abort);
	}
	if (abort) {
		pl.cnt.sdo_aborts++;
		out[SDO_O_FLAGS] |= SDO_FL_ABORT;
		wr16(out + SDO_O_SEGSZ, 4);
		wr32(out + SDO_O_DATA, abort);
		return SDO_O_DATA + 4;
	}
	wr16(out + SDO_O_SEGSZ, size);
	for (int i = 0; i < size; i++)
		out[SDO_O_DATA + i] = value >> (8 * i);
	n = SDO_O_DATA + size;
	return n;
}

static int serve(const uint8_t *f, int len, uint8_t *out)
{
	if (len < 22) {
		pl.cnt.truncated++;
		return 0;
	}
	uint8_t rcon = f[SDO_O_RSEQ] & 3, scon = f[SDO_O_SSEQ] & 3;
	uint8_t snr = f[SDO_O_SSEQ] >> 2;
	if (scon == CON_INIT) {               /* InitReq: ack it and send our own init */
		srv_state = SRV_INIT_ACKED;
		peer_node = f[PL_O_SRC];
		peer_snr = snr;
		my_snr = 0;
		return reply_header(f, out, CON_INIT, CON_INIT);
	}
	if (srv_state != SRV_CLOSED && f[PL_O_SRC] != peer_node) {
		/* another node without its own handshake: refuse, keep the open connection */
		pl.cnt.sdo_seq_errors++;
		pl_log("sdo frame from node %u outside its connection", f[PL_O_SRC]);
		return 0;
	}
	if (scon == CON_NONE) {               /* client closed the connection */
		sdo_server_reset();
		return 0;
	}
	if (scon != CON_VALID || srv_state == SRV_CLOSED) {
		pl.cnt.sdo_seq_errors++;
		pl_log("sdo frame without connection (scon %u)", scon);
		sdo_server_reset();
		peer_snr = snr;                   /* the refusal acknowledges this frame */
		return reply_header(f, out, CON_NONE, CON_NONE);
	}
	int fresh = snr != peer_snr;
	/* the command layer: a frame without one (shorter, or the NIL command 0 of a padded
	 * frame) is a bare acknowledgement of what we sent - no request, never answered */
	int has_cmd = len >= SDO_O_DATA && f[SDO_O_CMD];
	if (!fresh && srv_state == SRV_VALID) {
		/* the same sequence number again: a request whose answer was lost gets that
		 * answer again (never executed twice); so does a repeated InitResp (still in
		 * the handshake, rcon = init); a bare ack gets nothing */
		if (last_len && (has_cmd || rcon == CON_INIT)) {
			pl.cnt.sdo_resent++;
			memcpy(out, last, last_len);
			return last_len;
		}
		if (!has_cmd)
			pl.cnt.sdo_acks++;
		return 0;
	}
	peer_snr = snr;
	if (srv_state == SRV_INIT_ACKED) {    /* InitResp: connection valid */
		srv_state = SRV_VALID;
		if (!fresh || !has_cmd)
			return reply_header(f, out, CON_VALID, CON_VALID);
	}
	if (fresh && has_cmd)
		return command(f, len, out);
	pl.cnt.sdo_acks++;                    /* ack only (with a new sequence number) */
	return 0;
}

int sdo_server(const uint8_t *f, int len, uint8_t *out)
{
	int n = serve(f, len, out);
	if (n > 0 && n <= (int)sizeof(last) && out != last) {
		memcpy(last, out, n);
		last_len = n;
	}
	return n;
}
#endif
