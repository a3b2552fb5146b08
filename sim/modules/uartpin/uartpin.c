/* uartpin: a UART receiver (8N1, LSB first) on a one-bit TX pin of the SoC - the lighthouse
 * core's OOTX bridge (cores/lighthouse/uart.py) - that serves the received bytes on a TCP port
 * bound to 127.0.0.1, as a USB-serial adapter on a board's header would: the host reads it
 * with pyserial's `socket://127.0.0.1:<port>`.  One client at a time; bytes received while no
 * client is connected are dropped and counted; a byte whose stop bit is 0 is a framing error
 * (counted, dropped).  Sampling at the bit centres from the start bit's falling edge.
 * Args: {"port": "2346", "baud": "115200", "clk_hz": "50000000"}; pads "lh_uart" (tx).
 * At exit: "[uartpin] bytes=<n> sent=<n> dropped=<n> framing=<n>".
 */
#include <arpa/inet.h>
#include <errno.h>
#include <fcntl.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>
#include <json-c/json.h>
#include "error.h"
#include "modules.h"

#define ACCEPT_EVERY 65536     /* cycles between two accept() polls: 1.3 ms at 50 MHz */

struct uartpin {
  char *sys_clk, *tx;
  clk_edge_state_t edge;
  uint64_t cycle, start;
  double cpb;                  /* clocks per bit */
  int busy, bit, last;
  uint8_t byte;
  uint64_t next_sample;
  int lfd, cfd;
  unsigned long bytes, sent, dropped, framing;
};

static struct uartpin *the;   /* for the exit report */
static void uartpin_report(void);

static int uartpin_start(void *b) { return RC_OK; }

static char *arg(json_object *root, const char *key, const char *dflt) {
  json_object *o;
  return strdup(json_object_object_get_ex(root, key, &o) ? json_object_get_string(o) : dflt);
}

static int uartpin_new(void **sess, char *args) {
  struct uartpin *s = calloc(1, sizeof *s);
  json_object *root;
  struct sockaddr_in a = {0};
  int one = 1;
  if (!s) return RC_NOENMEM;
  if (!args || !(root = json_tokener_parse(args))) { fprintf(stderr, "[uartpin] bad args\n"); return RC_JSERROR; }
  char *port = arg(root, "port", "0"), *baud = arg(root, "baud", "115200"),
       *clk = arg(root, "clk_hz", "50000000");
  json_object_put(root);
  int p = atoi(port);
  double b = atof(baud), c = atof(clk);
  if (p < 1 || p > 65535 || b <= 0 || c < 4 * b) {
    fprintf(stderr, "[uartpin] bad args: port %s (1..65535), baud %s, clk_hz %s\n", port, baud, clk);
    return RC_JSERROR;
  }
  free(port); free(baud); free(clk);
  s->cpb = c / b;
  s->last = 1;
  s->cfd = -1;
  s->lfd = socket(AF_INET, SOCK_STREAM, 0);
  a.sin_family = AF_INET;
  a.sin_port = htons(p);
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);      /* never on the network */
  setsockopt(s->lfd, SOL_SOCKET, SO_REUSEADDR, &one, sizeof one);
  if (s->lfd < 0 || bind(s->lfd, (struct sockaddr *)&a, sizeof a) || listen(s->lfd, 1)) {
    fprintf(stderr, "[uartpin] cannot listen on 127.0.0.1:%d: %s\n", p, strerror(errno));
    return RC_ERROR;
  }
  fcntl(s->lfd, F_SETFL, O_NONBLOCK);
  the = s;
  atexit(uartpin_report);
  *sess = s;
  return RC_OK;
}

static int uartpin_add_pads(void *sess, struct pad_list_s *pl) {
  struct uartpin *s = sess;
  for (int i = 0; pl->pads[i].name; i++) {
    if (!strcmp(pl->name, "lh_uart") && !strcmp(pl->pads[i].name, "tx")) s->tx = pl->pads[i].signal;
    if (!strcmp(pl->name, "sys_clk") && !strcmp(pl->pads[i].name, "sys_clk"))
      s->sys_clk = pl->pads[i].signal;
  }
  return RC_OK;
}

static void deliver(struct uartpin *s, uint8_t b) {
  s->bytes++;
  if (s->cfd >= 0) {
    ssize_t n = send(s->cfd, &b, 1, MSG_DONTWAIT | MSG_NOSIGNAL);
    if (n == 1) { s->sent++; return; }
    if (n < 0 && errno != EAGAIN && errno != EWOULDBLOCK) { close(s->cfd); s->cfd = -1; }
  }
  s->dropped++;
}

static int uartpin_tick(void *sess, uint64_t t) {
  struct uartpin *s = sess;
  if (!s->tx || !clk_pos_edge(&s->edge, *s->sys_clk)) return RC_OK;
  uint64_t c = ++s->cycle;
  int level = *s->tx & 1;
  if (c % ACCEPT_EVERY == 0) {
    int fd = accept(s->lfd, NULL, NULL);
    if (fd >= 0) {                    /* a new client replaces the old one */
      if (s->cfd >= 0) close(s->cfd);
      s->cfd = fd;
    }
  }
  if (!s->busy) {
    if (s->last && !level) {          /* start bit */
      s->busy = 1;
      s->start = c;
      s->bit = 0;
      s->byte = 0;
      s->next_sample = c + (uint64_t)(1.5 * s->cpb);
    }
  } else if (c >= s->next_sample) {
    if (s->bit < 8) {
      s->byte |= level << s->bit;
      s->bit++;
      s->next_sample = s->start + (uint64_t)((1.5 + s->bit) * s->cpb);
    } else {
      if (level) deliver(s, s->byte);
      else s->framing++;
      s->busy = 0;
    }
  }
  s->last = level;
  return RC_OK;
}

/* LiteX's sim loop never calls a module's close: the counters are printed at exit (simctl's
 * max_cycles ends the run with exit()). */
static void uartpin_report(void) {
  struct uartpin *s = the;
  printf("[uartpin] bytes=%lu sent=%lu dropped=%lu framing=%lu\n", s->bytes, s->sent,
         s->dropped, s->framing);
  fflush(stdout);
  if (s->cfd >= 0) close(s->cfd);
  close(s->lfd);
}

static struct ext_module_s ext_mod = {
  "uartpin", uartpin_start, uartpin_new, uartpin_add_pads, NULL, uartpin_tick
};

int litex_sim_ext_module_init(int (*register_module)(struct ext_module_s *)) {
  return register_module(&ext_mod);
}
