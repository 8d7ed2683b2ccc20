/* The SIL plant over one period: `substeps` steps of h = ts / substeps under a constant
 * torque, of RK4 (order 4: the package's plant_substep kernel), Dormand and Prince's
 * fifth-order method (order 5: plant_substep_rk5) or Butcher's sixth-order method
 * (order 6: plant_substep_rk6), then the task-space readings from plant_sensors. The
 * runner picks the method and the count (hil_runner/bind/substeps.py). Both
 * the per-period binding (bind.PlantStep) and the C loop (sil_loop.c) step the plant
 * through this one function.
 *
 * Built with -DROBOT=<name> and the package on the include path; -DPLANT_RK5 and
 * -DPLANT_RK6 when the package has those kernels (packages of earlier codegens lack
 * one or both). */
#include <stdint.h>

#include "plant_step.h"

#define CAT2(a, b) a##b
#define CAT(a, b) CAT2(a, b)
#define R(x) CAT(ROBOT, x)
#define SUB_SZ(x) CAT(CAT(ROBOT, _plant_substep_SZ_), x)
#ifdef PLANT_RK5
#define SUB5_SZ(x) CAT(CAT(ROBOT, _plant_substep_rk5_SZ_), x)
#else
#define SUB5_SZ(x) 1
#endif
#ifdef PLANT_RK6
#define SUB6_SZ(x) CAT(CAT(ROBOT, _plant_substep_rk6_SZ_), x)
#else
#define SUB6_SZ(x) 1
#endif
#define SEN_SZ(x) CAT(CAT(ROBOT, _plant_sensors_SZ_), x)
#define MAX2(a, b) ((a) > (b) ? (a) : (b))
#define MAX4(a, b, c, d) MAX2(MAX2(a, b), MAX2(c, d))
#define SZ(x, least) MAX4(SUB_SZ(x), SUB5_SZ(x), SUB6_SZ(x), MAX2(SEN_SZ(x), least))

#define STATE_MAX 64

static const double* sarg[SZ(ARG, 4)];
static double* sres[SZ(RES, 2)];
static int siw[SZ(IW, 1)];
static double sw[SZ(W, 1)];

typedef int (*substep_fn)(const double** arg, double** res, int* iw, double* w, int mem);

/* state (2n) -> next (2n), x (m), x_dot (m); returns 0, or -1 for a bad size, count or
 * order (5 or 6 without its kernel) */
int32_t sil_plant(const double* state, const double* tau, double ts, double payload_delta,
                  int32_t order, int32_t substeps, int32_t n, double* next, double* x,
                  double* x_dot) {
  static double a[STATE_MAX], b[STATE_MAX];
  substep_fn substep;
  double h;
  int32_t i, s;
  if (substeps < 1 || n < 1 || 2 * n > STATE_MAX) return -1;
  switch (order) {
    case 4:
      substep = R(_plant_substep);
      break;
#ifdef PLANT_RK5
    case 5:
      substep = R(_plant_substep_rk5);
      break;
#endif
#ifdef PLANT_RK6
    case 6:
      substep = R(_plant_substep_rk6);
      break;
#endif
    default:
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
    (void)substep(sarg, sres, siw, sw, 0);
    for (i = 0; i < 2 * n; ++i) a[i] = b[i];
  }
  for (i = 0; i < 2 * n; ++i) next[i] = a[i];
  sarg[0] = a;
  sres[0] = x;
  sres[1] = x_dot;
  (void)R(_plant_sensors)(sarg, sres, siw, sw, 0);
  return 0;
}
