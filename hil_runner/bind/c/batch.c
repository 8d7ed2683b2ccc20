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
 * Returns 0, or 1 + the first row the kernel refused.
 *
 * batch_run_threads splits the rows over `threads` POSIX threads, each with work arrays
 * of its own (the sizes in `sz`: arg, res, iw, w); rows are independent, so the result
 * is the same bits for any number of threads. */
#include <math.h>
#include <pthread.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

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

typedef struct {
  batch_call call;
  int64_t first, rows, bad;
} batch_part;

static void* batch_worker(void* arg) {
  batch_part* part = (batch_part*)arg;
  batch_call* c = &part->call;
  int32_t i;
  int64_t bad;
  for (i = 0; i < c->n_in; ++i)
    if (c->in[i]) c->in[i] += part->first * c->in_stride[i];
  for (i = 0; i < c->n_out; ++i) c->out[i] += part->first * c->out_stride[i];
  bad = batch_run(c, part->rows);
  part->bad = bad ? bad + part->first : 0;
  return NULL;
}

#define BATCH_THREADS 64

int64_t batch_run_threads(const batch_call* c, int64_t rows, int32_t threads,
                          const int32_t* sz) {
  pthread_t id[BATCH_THREADS];
  batch_part part[BATCH_THREADS];
  void* mem[BATCH_THREADS];
  int started[BATCH_THREADS];
  int32_t t;
  int64_t bad = 0, per;
  size_t bytes;
  if (threads > BATCH_THREADS) threads = BATCH_THREADS;
  if (threads <= 1 || rows < 2 * (int64_t)threads) return batch_run(c, rows);
  per = (rows + threads - 1) / threads;
  /* each thread's arg, res (pointers), iw (int), w and cs (double) in one block */
  bytes = (size_t)sz[0] * sizeof(double*) + (size_t)sz[1] * sizeof(double*) +
          (size_t)sz[2] * sizeof(int) + ((size_t)sz[3] + 2u * (size_t)c->nq + 1u) *
          sizeof(double) + 64u;
  for (t = 0; t < threads; ++t) {
    char* block;
    mem[t] = malloc(bytes);
    started[t] = 0;
    if (!mem[t]) continue;
    block = (char*)mem[t];
    part[t].call = *c;
    part[t].call.w = (double*)block;
    block += ((size_t)sz[3] + 2u * (size_t)c->nq + 1u) * sizeof(double);
    part[t].call.cs = part[t].call.w + sz[3];
    part[t].call.arg = (const double**)(void*)block;
    block += (size_t)sz[0] * sizeof(double*);
    part[t].call.res = (double**)(void*)block;
    block += (size_t)sz[1] * sizeof(double*);
    part[t].call.iw = (int*)(void*)block;
    part[t].first = t * per;
    part[t].rows = part[t].first >= rows ? 0 : (rows - part[t].first < per ? rows - part[t].first : per);
    part[t].bad = 0;
    started[t] = pthread_create(&id[t], NULL, batch_worker, &part[t]) == 0;
    if (!started[t]) batch_worker(&part[t]);  /* no thread: this one does its share */
  }
  for (t = 0; t < threads; ++t) {
    if (!mem[t]) {  /* no memory for its work arrays: the caller's arrays, in this thread */
      batch_part self;
      self.call = *c;
      self.first = t * per;
      self.rows = self.first >= rows ? 0 : (rows - self.first < per ? rows - self.first : per);
      batch_worker(&self);
      if (self.bad && (!bad || self.bad < bad)) bad = self.bad;
      continue;
    }
    if (started[t]) pthread_join(id[t], NULL);
    if (part[t].bad && (!bad || part[t].bad < bad)) bad = part[t].bad;
    free(mem[t]);
  }
  return bad;
}
