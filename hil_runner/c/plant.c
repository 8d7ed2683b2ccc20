/* The SIL plant over one period: `substeps` steps of h = ts / substeps under a constant
 * torque, of RK4 (order 4: the package's plant_substep kernel) or of Butcher's
 * sixth-order method (order 6: plant_substep_rk6), then the task-space readings from
 * plant_sensors. The runner picks the method and the count (hil_runner/loop.py,
 * plant_integration). Both the per-period binding (clib.PlantStep) and the C loop
 * (sil_loop.c) step the plant through this one function.
 *
 * Built with -DROBOT=<name> and the package on the include path; -DPLANT_RK6 when the
 * package has the sixth-order kernel (packages of older codegens do not), and
 * -DPLANT_INCREMENT_MAX=<rad> when it also has plant_substep_rk6_inc: that kernel is
 * tried first (one libm cos and sin per joint and step) and the plain one runs when it
 * reports a stage increment past the bound. */
#include <stdint.h>

#include "plant_step.h"

#define CAT2(a, b) a##b
#define CAT(a, b) CAT2(a, b)
#define R(x) CAT(ROBOT, x)
#define SUB_SZ(x) CAT(CAT(ROBOT, _plant_substep_SZ_), x)
#ifdef PLANT_RK6
#define SUB6_SZ(x) CAT(CAT(ROBOT, _plant_substep_rk6_SZ_), x)
#else
#define SUB6_SZ(x) 1
#endif
#ifdef PLANT_INCREMENT_MAX
#define INC_SZ(x) CAT(CAT(ROBOT, _plant_substep_rk6_inc_SZ_), x)
#else
#define INC_SZ(x) 1
#endif
#define SEN_SZ(x) CAT(CAT(ROBOT, _plant_sensors_SZ_), x)
#define MAX2(a, b) ((a) > (b) ? (a) : (b))

#define STATE_MAX 64

#define MAX3(a, b, c) MAX2(a, MAX2(b, c))

static const double* sarg[MAX3(SUB_SZ(ARG), MAX2(SUB6_SZ(ARG), INC_SZ(ARG)), MAX2(SEN_SZ(ARG), 4))];
static double* sres[MAX3(SUB_SZ(RES), MAX2(SUB6_SZ(RES), INC_SZ(RES)), MAX2(SEN_SZ(RES), 2))];
static int siw[MAX3(SUB_SZ(IW), MAX2(SUB6_SZ(IW), INC_SZ(IW)), MAX2(SEN_SZ(IW), 1))];
static double sw[MAX3(SUB_SZ(W), MAX2(SUB6_SZ(W), INC_SZ(W)), MAX2(SEN_SZ(W), 1))];

typedef int (*substep_fn)(const double** arg, double** res, int* iw, double* w, int mem);

/* The sixth-order step by angle addition on sarg, into sres[0]; 0 when a stage increment
 * passed the bound of its series (or is NaN), so the caller takes the plain step. */
static int32_t by_increments(void) {
#ifdef PLANT_INCREMENT_MAX
  double biggest;
  sres[1] = &biggest;
  (void)R(_plant_substep_rk6_inc)(sarg, sres, siw, sw, 0);
  return biggest <= PLANT_INCREMENT_MAX;
#else
  return 0;
#endif
}

/* state (2n) -> next (2n), x (m), x_dot (m); returns 0, or -1 for a bad size, count or
 * order (6 without the kernel) */
int32_t sil_plant(const double* state, const double* tau, double ts, double payload_delta,
                  int32_t order, int32_t substeps, int32_t n, double* next, double* x,
                  double* x_dot) {
  static double a[STATE_MAX], b[STATE_MAX];
  substep_fn substep = R(_plant_substep);
  double h;
  int32_t i, s;
  if (substeps < 1 || n < 1 || 2 * n > STATE_MAX) return -1;
  if (order == 6) {
#ifdef PLANT_RK6
    substep = R(_plant_substep_rk6);
#else
    return -1;
#endif
  } else if (order != 4) {
    return -1;
  }
  h = ts / (double)substeps;
  for (i = 0; i < 2 * n; ++i) a[i] = state[i];
  for (s = 0; s < substeps; ++s) {
    sarg[0] = a;
    sarg[1] = tau;
    sarg[2] = &h;
    sarg[3] = &payload_delta;
    sres[0] = b;
    if (order != 6 || !by_increments()) (void)substep(sarg, sres, siw, sw, 0);
    for (i = 0; i < 2 * n; ++i) a[i] = b[i];
  }
  for (i = 0; i < 2 * n; ++i) next[i] = a[i];
  sarg[0] = a;
  sres[0] = x;
  sres[1] = x_dot;
  (void)R(_plant_sensors)(sarg, sres, siw, sw, 0);
  return 0;
}
