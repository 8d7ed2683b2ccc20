/* One CasADi-convention kernel over `rows` states in one call (bind/kernels.py).
 *
 * Row r reads input i at in[i] + r * in_stride[i] (a stride of 0 broadcasts one value
 * to every row) and writes output o at out[o] + r * out_stride[o]. When the kernel
 * takes cs = [cos q; sin q] (cs_slot >= 0), it is computed here from the row's q, so a
 * caller passes q alone and no trigonometry is done twice. `arg` and `res` are the
 * kernel's own pointer work arrays (sz_arg, sz_res of <name>_work: CasADi may use the
 * slots past n_in and n_out as scratch); `iw`, `w` its integer and real work; `cs` holds
 * 2 nq reals.
 *
 * Returns 0, or 1 + the first row the kernel refused. */
#include <math.h>
#include <stdint.h>

#define BATCH_IO 16

typedef int (*kernel_fn)(const double** arg, double** res, int* iw, double* w, int mem);

typedef struct {
  kernel_fn f;
  int32_t n_in, n_out, cs_slot, q_slot, nq;
  const double* in[BATCH_IO];
  int64_t in_stride[BATCH_IO];
  double* out[BATCH_IO];
  int64_t out_stride[BATCH_IO];
  const double** arg;
  double** res;
  int* iw;
  double* w;
  double* cs;
} batch_call;

int64_t batch_run(const batch_call* c, int64_t rows) {
  int64_t r;
  int32_t i;
  if (c->n_in > BATCH_IO || c->n_out > BATCH_IO) return 1;
  for (r = 0; r < rows; ++r) {
    for (i = 0; i < c->n_in; ++i) c->arg[i] = c->in[i] ? c->in[i] + r * c->in_stride[i] : 0;
    if (c->cs_slot >= 0) {
      const double* q = c->arg[c->q_slot];
      for (i = 0; i < c->nq; ++i) {
        c->cs[i] = cos(q[i]);
        c->cs[c->nq + i] = sin(q[i]);
      }
      c->arg[c->cs_slot] = c->cs;
    }
    for (i = 0; i < c->n_out; ++i) c->res[i] = c->out[i] + r * c->out_stride[i];
    if (c->f(c->arg, c->res, c->iw, c->w, 0)) return r + 1;
  }
  return 0;
}
