/* uart_tcp: the SoC's sim UART (LiteX "sim" stream PHY) on a TCP port bound to 127.0.0.1.
 *
 * LiteX's serial2tcp listens on every interface; this module binds to loopback only, so a
 * simulated console is never reachable from the network.  One client at a time; bytes the
 * SoC sends while no client is connected are dropped (like an unplugged serial cable).
 * Args (sim_config.js): {"port": "2345"}.
 */
#include <arpa/inet.h>
#include <errno.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>
#include <event2/event.h>
#include <event2/listener.h>
#include <json-c/json.h>
#include "error.h"
#include "modules.h"

#define RXBUF 4096

struct uart_tcp {
  char *tx, *tx_valid, *tx_ready;   /* SoC -> host */
  char *rx, *rx_valid, *rx_ready;   /* host -> SoC */
  char *sys_clk;
  clk_edge_state_t edge;
  struct event *ev;
  int fd;                           /* connected client, -1 if none */
  unsigned char buf[RXBUF];
  int head, len;
};

static struct event_base *base;

static int get_arg(const char *args, const char *key, char **out) {
  json_object *root, *obj;
  *out = NULL;
  if (!args || !(root = json_tokener_parse(args))) {
    fprintf(stderr, "[uart_tcp] bad or missing args: %s\n", args ? args : "(none)");
    return RC_JSERROR;
  }
  if (!json_object_object_get_ex(root, key, &obj)) {
    fprintf(stderr, "[uart_tcp] missing arg \"%s\" in %s\n", key, args);
    json_object_put(root);
    return RC_JSERROR;
  }
  *out = strdup(json_object_get_string(obj));
  json_object_put(root);
  return RC_OK;
}

static void drop_client(struct uart_tcp *s) {
  if (s->ev) { event_del(s->ev); event_free(s->ev); s->ev = NULL; }
  if (s->fd >= 0) { close(s->fd); s->fd = -1; }
}

static void on_read(evutil_socket_t fd, short what, void *arg) {
  struct uart_tcp *s = arg;
  unsigned char tmp[512];
  ssize_t n = read(fd, tmp, sizeof tmp);
  if (n <= 0) { drop_client(s); return; }
  for (ssize_t i = 0; i < n && s->len < RXBUF; i++) {
    s->buf[(s->head + s->len) % RXBUF] = tmp[i];
    s->len++;
  }
}

static void on_accept(struct evconnlistener *l, evutil_socket_t fd, struct sockaddr *a, int alen, void *arg) {
  struct uart_tcp *s = arg;
  drop_client(s);   /* a new client replaces the old one */
  s->fd = fd;
  s->ev = event_new(base, fd, EV_READ | EV_PERSIST, on_read, s);
  event_add(s->ev, NULL);
}

static int uart_tcp_start(void *b) { base = b; return RC_OK; }

static int uart_tcp_new(void **sess, char *args) {
  char *cport;
  int port;
  struct sockaddr_in sin;
  struct uart_tcp *s;
  struct evconnlistener *l;
  if (get_arg(args, "port", &cport) != RC_OK) return RC_JSERROR;
  port = atoi(cport);
  free(cport);
  if (port <= 0 || port > 65535) { fprintf(stderr, "[uart_tcp] invalid port\n"); return RC_ERROR; }
  s = calloc(1, sizeof *s);
  if (!s) return RC_NOENMEM;
  s->fd = -1;
  memset(&sin, 0, sizeof sin);
  sin.sin_family = AF_INET;
  sin.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  sin.sin_port = htons(port);
  l = evconnlistener_new_bind(base, on_accept, s, LEV_OPT_CLOSE_ON_FREE | LEV_OPT_REUSEABLE, -1,
                              (struct sockaddr *)&sin, sizeof sin);
  if (!l) { fprintf(stderr, "[uart_tcp] cannot bind 127.0.0.1:%d: %s\n", port, strerror(errno)); return RC_ERROR; }
  printf("[uart_tcp] console on 127.0.0.1:%d\n", port);
  fflush(stdout);
  *sess = s;
  return RC_OK;
}

static void *pad(struct pad_s *pads, const char *name) {
  for (int i = 0; pads[i].name; i++)
    if (!strcmp(pads[i].name, name)) return pads[i].signal;
  return NULL;
}

static int uart_tcp_add_pads(void *sess, struct pad_list_s *pl) {
  struct uart_tcp *s = sess;
  if (!strcmp(pl->name, "serial")) {
    s->rx = pad(pl->pads, "sink_data");  s->rx_valid = pad(pl->pads, "sink_valid");
    s->rx_ready = pad(pl->pads, "sink_ready");
    s->tx = pad(pl->pads, "source_data"); s->tx_valid = pad(pl->pads, "source_valid");
    s->tx_ready = pad(pl->pads, "source_ready");
  } else if (!strcmp(pl->name, "sys_clk")) {
    s->sys_clk = pad(pl->pads, "sys_clk");
  }
  return RC_OK;
}

static int uart_tcp_tick(void *sess, uint64_t t) {
  struct uart_tcp *s = sess;
  if (!clk_pos_edge(&s->edge, *s->sys_clk)) return RC_OK;
  *s->tx_ready = 1;
  if (*s->tx_valid && s->fd >= 0) {
    unsigned char c = *s->tx;
    if (write(s->fd, &c, 1) != 1) drop_client(s);
  }
  *s->rx_valid = 0;
  if (s->len) {
    *s->rx = s->buf[s->head];
    *s->rx_valid = 1;
    if (*s->rx_ready) { s->head = (s->head + 1) % RXBUF; s->len--; }
  }
  return RC_OK;
}

static struct ext_module_s ext_mod = {
  "uart_tcp", uart_tcp_start, uart_tcp_new, uart_tcp_add_pads, NULL, uart_tcp_tick
};

int litex_sim_ext_module_init(int (*register_module)(struct ext_module_s *)) {
  return register_module(&ext_mod);
}
