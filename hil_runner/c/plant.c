/* The SIL plant over one period: `substeps` RK4 steps of h = ts / substeps under a
 * constant torque, then the task-space readings, from the package's plant_substep and
 * plant_sensors kernels. The runner picks substeps so that h <= 0.5 ms (hil_runner/loop.py,
 * plant_substeps): Ts/10 at the paper's 5 ms, the same arithmetic as the package's own
 * plant_step there. Both the per-period binding (clib.PlantStep) and the C loop
 * (sil_loop.c) step the plant through this one function.
 *
 * Built with -DROBOT=<name> and the package on the include path. */
#include <stdint.h>

#include "plant_step.h"

#define CAT2(a, b) a##b
#define CAT(a, b) CAT2(a, b)
#define R(x) CAT(ROBOT, x)
#define SUB_SZ(x) CAT(CAT(ROBOT, _plant_substep_SZ_), x)
#define SEN_SZ(x) CAT(CAT(ROBOT, _plant_sensors_SZ_), x)
#define MAX2(a, b) ((a) > (b) ? (a) : (b))

#define STATE_MAX 64

static const double* sarg[MAX2(SUB_SZ(ARG), MAX2(SEN_SZ(ARG), 4))];
static double* sres[MAX2(SUB_SZ(RES), MAX2(SEN_SZ(RES), 2))];
static int siw[MAX2(SUB_SZ(IW), MAX2(SEN_SZ(IW), 1))];
static double sw[MAX2(SUB_SZ(W), MAX2(SEN_SZ(W), 1))];

/* state (2n) -> next (2n), x (m), x_dot (m); returns 0, or -1 for a bad size or count */
int32_t sil_plant(const double* state, const double* tau, double ts, double payload_delta,
                  int32_t substeps, int32_t n, double* next, double* x, double* x_dot) {
  static double a[STATE_MAX], b[STATE_MAX];
  double h;
  int32_t i, s;
  if (substeps < 1 || n < 1 || 2 * n > STATE_MAX) return -1;
  h = ts / (double)substeps;
  for (i = 0; i < 2 * n; ++i) a[i] = state[i];
  for (s = 0; s < substeps; ++s) {
    sarg[0] = a;
    sarg[1] = tau;
    sarg[2] = &h;
    sarg[3] = &payload_delta;
    sres[0] = b;
    (void)R(_plant_substep)(sarg, sres, siw, sw, 0);
    for (i = 0; i < 2 * n; ++i) a[i] = b[i];
  }
  for (i = 0; i < 2 * n; ++i) next[i] = a[i];
  sarg[0] = a;
  sres[0] = x;
  sres[1] = x_dot;
  (void)R(_plant_sensors)(sarg, sres, siw, sw, 0);
  return 0;
}
