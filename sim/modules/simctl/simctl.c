/* simctl: counts sys_clk cycles and ends the simulation after "max_cycles" (0 = never).
 *
 * At the end it prints one machine-readable line,
 *   [simctl] cycles=<n> wall_s=<seconds>
 * so benchmarks can measure simulated cycles per wall-clock second without tracing.
 * Args: {"max_cycles": "50000000"}.
 */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <json-c/json.h>
#include "error.h"
#include "modules.h"

struct simctl {
  char *sys_clk;
  clk_edge_state_t edge;
  unsigned long long cycles, max_cycles;
  struct timespec t0;
};

static int simctl_start(void *b) { return RC_OK; }

static int simctl_new(void **sess, char *args) {
  struct simctl *s = calloc(1, sizeof *s);
  json_object *root, *obj;
  if (!s) return RC_NOENMEM;
  if (args && (root = json_tokener_parse(args))) {
    if (json_object_object_get_ex(root, "max_cycles", &obj))
      s->max_cycles = strtoull(json_object_get_string(obj), NULL, 10);
    json_object_put(root);
  }
  clock_gettime(CLOCK_MONOTONIC, &s->t0);
  *sess = s;
  return RC_OK;
}

static int simctl_add_pads(void *sess, struct pad_list_s *pl) {
  struct simctl *s = sess;
  if (!strcmp(pl->name, "sys_clk"))
    for (int i = 0; pl->pads[i].name; i++)
      if (!strcmp(pl->pads[i].name, "sys_clk")) s->sys_clk = pl->pads[i].signal;
  return RC_OK;
}

static int simctl_tick(void *sess, uint64_t t) {
  struct simctl *s = sess;
  struct timespec now;
  if (!clk_pos_edge(&s->edge, *s->sys_clk)) return RC_OK;
  if (++s->cycles == s->max_cycles) {
    clock_gettime(CLOCK_MONOTONIC, &now);
    printf("\n[simctl] cycles=%llu wall_s=%.3f\n", s->cycles,
           (now.tv_sec - s->t0.tv_sec) + (now.tv_nsec - s->t0.tv_nsec) * 1e-9);
    fflush(stdout);
    exit(0);
  }
  return RC_OK;
}

static struct ext_module_s ext_mod = {
  "simctl", simctl_start, simctl_new, simctl_add_pads, NULL, simctl_tick
};

int litex_sim_ext_module_init(int (*register_module)(struct ext_module_s *)) {
  return register_module(&ext_mod);
}
