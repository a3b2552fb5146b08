/* espudp: the virtual ESP8266 behind the lighthouse core's SPI bridge (cores/lighthouse/esp.py).
 *
 * An SPI mode-0 slave on the "lh_esp" pads (sck, mosi, cs_n: MOSI sampled on the rising SCK
 * edge, MSB first) that sends the eight data words of each transfer as one UDP datagram to
 * 127.0.0.1:<port>: the thesis' ESP-to-UDP path.  A transfer is CS low .. CS high; it must be
 * 34 bytes starting with 0x02 0x00 (the ESP's "write data" command and address), else it is
 * counted bad and not sent.  Formats (docs/simulation.md):
 *   drt1 (default): software/darkroom/inputs.py's timestamped datagram: "DRT1", u32 seq,
 *         u16 count = 8, u16 flags = 1 (snapshot: a sensor's word may repeat its last one,
 *         the bridge sends the latest word of every sensor), 8 x (u32 t_us, u32 word); t_us =
 *         simulated time at CS low (an ESP would use its own clock; the sim's is the truth's).
 *   plain: the 32 data bytes, as the thesis' ESP firmware forwards them.
 * Args: {"port": "5005", "clk_hz": "50000000", "format": "drt1"}.  At exit it
 * prints "[espudp] transfers=<n> sent=<n> bad=<n> send_errors=<n>".
 */
#include <arpa/inet.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>
#include <json-c/json.h>
#include "error.h"
#include "modules.h"

#define XFER 34

struct espudp {
  char *sys_clk, *sck, *mosi, *cs_n;
  clk_edge_state_t edge;
  int last_sck, last_cs;
  uint64_t cycle, cs_cycle;
  double clk_hz;
  int fd, plain;
  struct sockaddr_in to;
  uint8_t buf[XFER + 1];
  int nbits, nbytes, overflow;
  uint32_t seq;
  unsigned long transfers, sent, bad, send_errors;
};

static struct espudp *the;   /* for the exit report */
static void espudp_report(void);

static int espudp_start(void *b) { return RC_OK; }

static char *arg(json_object *root, const char *key, const char *dflt) {
  json_object *o;
  return strdup(json_object_object_get_ex(root, key, &o) ? json_object_get_string(o) : dflt);
}

static int espudp_new(void **sess, char *args) {
  struct espudp *s = calloc(1, sizeof *s);
  json_object *root;
  if (!s) return RC_NOENMEM;
  if (!args || !(root = json_tokener_parse(args))) { fprintf(stderr, "[espudp] bad args\n"); return RC_JSERROR; }
  char *port = arg(root, "port", "0"), *clk = arg(root, "clk_hz", "50000000"),
       *fmt = arg(root, "format", "drt1");
  json_object_put(root);
  int p = atoi(port);
  s->clk_hz = atof(clk);
  s->plain = !strcmp(fmt, "plain");
  if (p < 1 || p > 65535 || s->clk_hz <= 0 || (!s->plain && strcmp(fmt, "drt1"))) {
    fprintf(stderr, "[espudp] bad args: port %s (1..65535), clk_hz %s, format %s (drt1|plain)\n",
            port, clk, fmt);
    return RC_JSERROR;
  }
  free(port); free(clk); free(fmt);
  s->fd = socket(AF_INET, SOCK_DGRAM, 0);
  if (s->fd < 0) { perror("[espudp] socket"); return RC_ERROR; }
  s->to.sin_family = AF_INET;
  s->to.sin_port = htons(p);
  s->to.sin_addr.s_addr = htonl(INADDR_LOOPBACK);   /* loopback only: never the network */
  s->last_cs = 1;
  the = s;
  atexit(espudp_report);
  *sess = s;
  return RC_OK;
}

static int espudp_add_pads(void *sess, struct pad_list_s *pl) {
  struct espudp *s = sess;
  for (int i = 0; pl->pads[i].name; i++) {
    if (!strcmp(pl->name, "lh_esp")) {
      if (!strcmp(pl->pads[i].name, "sck")) s->sck = pl->pads[i].signal;
      if (!strcmp(pl->pads[i].name, "mosi")) s->mosi = pl->pads[i].signal;
      if (!strcmp(pl->pads[i].name, "cs_n")) s->cs_n = pl->pads[i].signal;
    }
    if (!strcmp(pl->name, "sys_clk") && !strcmp(pl->pads[i].name, "sys_clk"))
      s->sys_clk = pl->pads[i].signal;
  }
  return RC_OK;
}

static void put32(uint8_t *p, uint32_t v) { p[0] = v; p[1] = v >> 8; p[2] = v >> 16; p[3] = v >> 24; }

static void finish(struct espudp *s) {
  s->transfers++;
  if (s->overflow || s->nbits || s->nbytes != XFER || s->buf[0] != 0x02 || s->buf[1] != 0x00) {
    s->bad++;
    return;
  }
  uint8_t d[12 + 8 * 8];
  size_t n;
  if (s->plain) {
    memcpy(d, s->buf + 2, 32);
    n = 32;
  } else {
    uint32_t t_us = (uint32_t)(uint64_t)(s->cs_cycle * 1e6 / s->clk_hz);
    memcpy(d, "DRT1", 4);
    put32(d + 4, s->seq++);
    d[8] = 8; d[9] = 0; d[10] = 1; d[11] = 0;            /* count 8, flags 1 = snapshot */
    for (int w = 0; w < 8; w++) {
      put32(d + 12 + 8 * w, t_us);
      memcpy(d + 16 + 8 * w, s->buf + 2 + 4 * w, 4);   /* the words are little-endian on the wire */
    }
    n = sizeof d;
  }
  if (sendto(s->fd, d, n, 0, (struct sockaddr *)&s->to, sizeof s->to) == (ssize_t)n) s->sent++;
  else s->send_errors++;     /* nobody listening yet: like a datagram lost on Wi-Fi */
}

static int espudp_tick(void *sess, uint64_t t) {
  struct espudp *s = sess;
  if (!s->cs_n || !clk_pos_edge(&s->edge, *s->sys_clk)) return RC_OK;
  s->cycle++;
  int cs = *s->cs_n & 1, sck = *s->sck & 1;
  if (s->last_cs && !cs) {
    s->cs_cycle = s->cycle;
    s->nbits = s->nbytes = s->overflow = 0;
  } else if (!s->last_cs && cs) {
    finish(s);
  } else if (!cs && sck && !s->last_sck) {
    int b = *s->mosi & 1;
    if (s->nbytes >= XFER) s->overflow = 1;
    else {
      s->buf[s->nbytes] = (uint8_t)(s->buf[s->nbytes] << 1 | b);
      if (++s->nbits == 8) { s->nbits = 0; s->nbytes++; }
    }
  }
  s->last_cs = cs;
  s->last_sck = sck;
  return RC_OK;
}

/* LiteX's sim loop never calls a module's close: the counters are printed at exit (simctl's
 * max_cycles ends the run with exit()). */
static void espudp_report(void) {
  struct espudp *s = the;
  printf("[espudp] transfers=%lu sent=%lu bad=%lu send_errors=%lu\n", s->transfers, s->sent,
         s->bad, s->send_errors);
  fflush(stdout);
  close(s->fd);
}

static struct ext_module_s ext_mod = {
  "espudp", espudp_start, espudp_new, espudp_add_pads, NULL, espudp_tick
};

int litex_sim_ext_module_init(int (*register_module)(struct ext_module_s *)) {
  return register_module(&ext_mod);
}
