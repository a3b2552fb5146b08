/* pcaptap: records every frame on an RMII receive pair (crs_dv, rxd[1:0], one di-bit per
 * sys_clk, LSB first) into a pcap file with nanosecond timestamps taken from the clock count,
 * so frame timing in the file is exact to the cycle.  Frames are written as received,
 * FCS included: readers check it (Python with zlib, tshark with eth.assume_fcs).
 * A frame's timestamp is the clock of its first preamble di-bit (carrier rise).
 * Args: {"file": "capture.pcap", "clk_hz": "50000000"}.  Pads: crs_dv, rxd.
 */
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <json-c/json.h>
#include "error.h"
#include "modules.h"

#define MAX_FRAME 2048

enum { IDLE, PREAMBLE, DATA };

struct pcaptap {
  char *sys_clk, *crs_dv, *rxd;
  clk_edge_state_t edge;
  FILE *f;
  unsigned long long cycles, start, clk_hz;
  int state, nd, len;
  uint8_t byte, buf[MAX_FRAME];
};

static int pcaptap_start(void *b) { return RC_OK; }

static void put32(FILE *f, uint32_t v) { fwrite(&v, 4, 1, f); }   /* host order, as pcap */

static int pcaptap_new(void **sess, char *args) {
  struct pcaptap *s = calloc(1, sizeof *s);
  const char *file = "capture.pcap";
  json_object *root = NULL, *obj;
  if (!s) return RC_NOENMEM;
  s->clk_hz = 50000000;
  if (args && (root = json_tokener_parse(args))) {
    if (json_object_object_get_ex(root, "file", &obj)) file = json_object_get_string(obj);
    if (json_object_object_get_ex(root, "clk_hz", &obj))
      s->clk_hz = strtoull(json_object_get_string(obj), NULL, 10);
  }
  s->f = fopen(file, "wb");
  if (!s->f) {
    fprintf(stderr, "[pcaptap] cannot create %s\n", file);
    return RC_ERROR;
  }
  if (root) json_object_put(root);
  put32(s->f, 0xa1b23c4d);                       /* pcap, nanosecond timestamps */
  uint16_t ver[2] = {2, 4};
  fwrite(ver, 2, 2, s->f);
  /* Ethernet; bit 26 + bits 28-31 = 2: every frame ends in a 4-byte FCS (tshark checks it) */
  put32(s->f, 0); put32(s->f, 0); put32(s->f, 65535); put32(s->f, 1u | (1u << 26) | (2u << 28));
  fflush(s->f);
  *sess = s;
  return RC_OK;
}

static int pcaptap_add_pads(void *sess, struct pad_list_s *pl) {
  struct pcaptap *s = sess;
  for (int i = 0; pl->pads[i].name; i++) {
    if (!strcmp(pl->name, "sys_clk") && !strcmp(pl->pads[i].name, "sys_clk"))
      s->sys_clk = pl->pads[i].signal;
    if (!strcmp(pl->pads[i].name, "crs_dv")) s->crs_dv = pl->pads[i].signal;
    if (!strcmp(pl->pads[i].name, "rxd")) s->rxd = pl->pads[i].signal;
  }
  return RC_OK;
}

static void frame_done(struct pcaptap *s) {
  unsigned long long ns = s->start * 1000000000ull / s->clk_hz;
  put32(s->f, ns / 1000000000ull);
  put32(s->f, ns % 1000000000ull);
  put32(s->f, s->len);
  put32(s->f, s->len);
  fwrite(s->buf, 1, s->len, s->f);
  fflush(s->f);
}

static int pcaptap_tick(void *sess, uint64_t t) {
  struct pcaptap *s = sess;
  if (!s->sys_clk || !s->crs_dv || !s->rxd || !clk_pos_edge(&s->edge, *s->sys_clk))
    return RC_OK;
  s->cycles++;
  int dv = *s->crs_dv & 1, d = *s->rxd & 3;
  switch (s->state) {
  case IDLE:
    if (dv) {
      s->state = PREAMBLE;
      s->start = s->cycles;
    }
    break;
  case PREAMBLE:                                  /* 01 01 ... 01 11 = 0x55 x 7, 0xD5 */
    if (!dv) s->state = IDLE;
    else if (d == 3) {
      s->state = DATA;
      s->nd = s->len = 0;
      s->byte = 0;
    }
    break;
  case DATA:
    if (!dv) {
      if (s->len) frame_done(s);                  /* a trailing partial byte is dropped */
      s->state = IDLE;
      break;
    }
    s->byte |= d << (2 * s->nd);
    if (++s->nd == 4) {
      if (s->len < MAX_FRAME) s->buf[s->len++] = s->byte;
      s->nd = 0;
      s->byte = 0;
    }
    break;
  }
  return RC_OK;
}

static struct ext_module_s ext_mod = {
  "pcaptap", pcaptap_start, pcaptap_new, pcaptap_add_pads, NULL, pcaptap_tick
};

int litex_sim_ext_module_init(int (*register_module)(struct ext_module_s *)) {
  return register_module(&ext_mod);
}
