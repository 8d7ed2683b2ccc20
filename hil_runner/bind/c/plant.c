/* The SIL plant over one period: the package's own <robot>_plant_advance (its method and
 * steps chosen by the runner's rule, contract/integration.py), then the task-space
 * readings. Both the per-period binding (bind.PlantStep) and the C loop (sil_loop.c) step
 * the plant through this one function; the work arrays are this library's (one plant a
 * process: the runner's).
 *
 * Built with -DROBOT=<name> and the package on the include path. */
#include <stdint.h>

#include "plant_step.h"

#define CAT2(a, b) a##b
#define CAT(a, b) CAT2(a, b)
#define R(x) CAT(ROBOT, x)
#define ADV_SZ(x) CAT(CAT(ROBOT, _plant_advance_SZ_), x)
#define AT_LEAST_1(x) ((x) > 0 ? (x) : 1)

static int iw[AT_LEAST_1(ADV_SZ(IW))];
static double w[AT_LEAST_1(ADV_SZ(W))];

/* state (2n) -> next (2n), x (m), x_dot (m), method (2: the order and the steps it
 * took); returns 0, or -1 for a period advance refuses (negative, too long, not a
 * number) */
int32_t sil_plant(const double* state, const double* tau, double ts, double payload_delta,
                  double* next, double* x, double* x_dot, double* method) {
  const double* arg[ADV_SZ(ARG)];
  double* res[ADV_SZ(RES)];
  arg[0] = state;
  arg[1] = tau;
  arg[2] = &ts;
  arg[3] = &payload_delta;
  res[0] = next;
  res[1] = x;
  res[2] = x_dot;
  res[3] = method;
  return R(_plant_advance)(arg, res, iw, w, 0) == 0 ? 0 : -1;
}
