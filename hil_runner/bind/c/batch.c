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
 * Where the package has the kernel four states at a time (kernels_lanes.c, `lanes`),
 * rows go through it BATCH_LANES at a time, transposed into its blocks and back (the
 * last rows, fewer than BATCH_LANES, one at a time): the same bits as the scalar
 * kernel, about 3x faster on the Panda's inverse dynamics with AVX2.
 *
 * Returns 0, or 1 + the first row the kernel refused.
 *
 * batch_run_threads shares the rows out over `threads` POSIX threads, each with work
 * arrays of its own (the sizes in `sz`: arg, res, iw, w); rows are independent, so the
 * result is the same bits for any number of threads.
 *
 * cos and sin are this file's own (cs_of): libm's cost about 19 ns a pair here, so a
 * UR5 state's six pairs took longer than its whole mass-matrix kernel. cs_of takes 8
 * values at a time through the same instructions whatever the batch size or thread
 * count, so a batch equals one state at a time bit for bit; it is within 2.2 ulp of
 * the exact values (tests/runner/test_model_api.py measures it against mpmath), libm
 * within 0.5. */
#include <math.h>
#include <pthread.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#define BATCH_IO 16

/* --- cos and sin, 8 values at a time ------------------------------------------------
 * x = j pi/2 + r, |r| <= pi/4: j by rounding x 2/pi (adding 1.5 2^52 rounds to an
 * integer and leaves j mod 4 in the low bits); r by Cody-Waite, pi/2 in three parts
 * whose first two have 33 significant bits, so j times them is exact for |j| < 2^20.
 * On |r| <= pi/4 the Taylor series of sin to r^15 and of cos to r^16 are within half
 * an ulp (the first terms left out, r^17/17! and r^18/18!, are below 1e-16). The
 * quadrant swaps and negates by bit masks, without branches, so the compiler
 * vectorises the lanes (2 vectors of 4 with AVX2, 4 of 2 with SSE2, whose dependency
 * chains the processor overlaps: the same IEEE operations, so the same bits; neither
 * build may use FMA instructions, so nothing is contracted into one). Beyond 1e5 rad,
 * NaN, inf and 0: libm. */
#define CS_LANES 8
#define CS_LIMIT 1.0e5
#define CS_BUF 512 /* q values whose cs one chunk of rows computes together */

/* an AVX2 build beside the baseline one, chosen when the library loads (BATCH_NO_CLONES:
 * the baseline alone, which the tests compare with the AVX2 build bit for bit) */
#if defined(__GNUC__) && defined(__x86_64__) && defined(__linux__) && !defined(BATCH_NO_CLONES)
#define CS_CLONES __attribute__((target_clones("avx2", "default")))
#else
#define CS_CLONES
#endif
#if defined(__GNUC__)
#define CS_INLINE __attribute__((always_inline)) inline
#else
#define CS_INLINE inline
#endif

static CS_INLINE void cs_lanes(const double* restrict x, double* restrict c, double* restrict s) {
  const double two_over_pi = 6.36619772367581382433e-01;
  const double pio2_1 = 0x1.921fb544p+0, pio2_2 = 0x1.0b4611a6p-34,
               pio2_3 = 0x1.3198a2e037073p-69;
  const double shift = 6755399441055744.0;
  int l;
  for (l = 0; l < CS_LANES; ++l) {
    double t = x[l] * two_over_pi + shift;
    double j = t - shift;
    double r = ((x[l] - j * pio2_1) - j * pio2_2) - j * pio2_3;
    double z = r * r;
    double sin_r = r + r * z * (-1.0 / 6.0 + z * (1.0 / 120.0 + z * (-1.0 / 5040.0 +
                   z * (1.0 / 362880.0 + z * (-1.0 / 39916800.0 + z * (1.0 / 6227020800.0 +
                   z * (-1.0 / 1307674368000.0)))))));
    double cos_r = 1.0 + z * (-0.5 + z * (1.0 / 24.0 + z * (-1.0 / 720.0 +
                   z * (1.0 / 40320.0 + z * (-1.0 / 3628800.0 + z * (1.0 / 479001600.0 +
                   z * (-1.0 / 87178291200.0 + z * (1.0 / 20922789888000.0))))))));
    uint64_t u, bs, bc, swap, so, co;
    memcpy(&u, &t, sizeof u);
    swap = (uint64_t)0 - (u & 1u); /* all ones in quadrants 1 and 3: sin and cos swap */
    memcpy(&bs, &sin_r, sizeof bs);
    memcpy(&bc, &cos_r, sizeof bc);
    so = ((bs & ~swap) | (bc & swap)) ^ ((u & 2u) << 62);        /* sin < 0 in 2, 3 */
    co = ((bc & ~swap) | (bs & swap)) ^ (((u + 1u) & 2u) << 62); /* cos < 0 in 1, 2 */
    memcpy(&s[l], &so, sizeof so);
    memcpy(&c[l], &co, sizeof co);
  }
  for (l = 0; l < CS_LANES; ++l)
    if (!(fabs(x[l]) <= CS_LIMIT) || x[l] == 0.0) { /* and sin(-0) = -0, as libm's */
      c[l] = cos(x[l]);
      s[l] = sin(x[l]);
    }
}

/* cos and sin of x[0..n), CS_LANES at a time (the last few through a padded block),
 * the blocks in one function so that their dependency chains overlap too. */
CS_CLONES
static void cs_of(const double* x, int64_t n, double* c, double* s) {
  int64_t i = 0;
  for (; i + CS_LANES <= n; i += CS_LANES) cs_lanes(x + i, c + i, s + i);
  if (i < n) {
    double xp[CS_LANES] = {0.0}, cp[CS_LANES], sp[CS_LANES];
    int64_t k;
    for (k = i; k < n; ++k) xp[k - i] = x[k];
    cs_lanes(xp, cp, sp);
    for (k = i; k < n; ++k) {
      c[k] = cp[k - i];
      s[k] = sp[k - i];
    }
  }
}

/* cs_of for the tests, which hold it to exact values */
void batch_cs(const double* x, int64_t n, double* c, double* s) { cs_of(x, n, c, s); }

typedef int (*kernel_fn)(const double** arg, double** res, int* iw, double* w, int mem);
/* <kernel>_lanes of the package's kernels_lanes.c: BATCH_LANES states at a time, each
 * input and output a block of BATCH_LANES values per nonzero (block[k * BATCH_LANES +
 * lane]); every lane the scalar kernel's bits */
typedef void (*lanes_fn)(const double* const* arg, double* const* res);

#define BATCH_LANES 4
#define LANE_BUF 16384 /* doubles of one lane block's inputs and outputs (128 KiB) */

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
  lanes_fn lanes; /* 0: one row at a time */
  int32_t in_size[BATCH_IO], out_size[BATCH_IO]; /* nonzeros of each, cs's 2 nq */
} batch_call;

/* cs of a run of rows: rows whose q lie one after another (a batch) have theirs
 * computed CS_BUF values at a time, so the lane blocks of cs_of run back to back */
typedef struct {
  double cos_q[CS_BUF], sin_q[CS_BUF];
  int64_t first, chunk;
} cs_rows;

static void cs_rows_init(const batch_call* c, cs_rows* k) {
  k->first = 0;
  k->chunk = 1;
  if (c->cs_slot >= 0 && c->in[c->q_slot] && c->in_stride[c->q_slot] == c->nq &&
      c->nq <= CS_BUF)
    k->chunk = CS_BUF / c->nq;
}

/* cs = [cos q; sin q] of row r of `rows` (rows asked for in increasing order) */
static void row_cs(const batch_call* c, cs_rows* k, int64_t r, int64_t rows, double* cs) {
  const int32_t nq = c->nq;
  const double* q = c->in[c->q_slot] ? c->in[c->q_slot] + r * c->in_stride[c->q_slot] : 0;
  int32_t i;
  if (k->chunk > 1) {
    if (r == 0 || r >= k->first + k->chunk) {
      k->first = r;
      cs_of(q, (rows - r < k->chunk ? rows - r : k->chunk) * nq, k->cos_q, k->sin_q);
    }
    memcpy(cs, k->cos_q + (r - k->first) * nq, (size_t)nq * sizeof(double));
    memcpy(cs + nq, k->sin_q + (r - k->first) * nq, (size_t)nq * sizeof(double));
  } else if (q) {
    cs_of(q, nq, cs, cs + nq);
  } else {
    for (i = 0; i < 2 * nq; ++i) cs[i] = i < nq ? 1.0 : 0.0; /* q = 0 */
  }
}

/* Whether the lane blocks of c's inputs and outputs fit LANE_BUF */
static int lanes_fit(const batch_call* c) {
  int64_t total = 0;
  int32_t i;
  if (!c->lanes) return 0;
  for (i = 0; i < c->n_in; ++i) total += c->in_size[i];
  for (i = 0; i < c->n_out; ++i) total += c->out_size[i];
  return total * BATCH_LANES <= LANE_BUF && (c->cs_slot < 0 || 2 * c->nq <= CS_BUF);
}

/* rows[0..BATCH_LANES) of `size` values each into one lane block (the four-row form
 * is the whole of the work: a 4 x size transpose the compiler keeps in registers) */
static void to_block(const double* const* rows, int32_t size, double* block) {
  int32_t j;
  for (j = 0; j < size; ++j) {
    block[j * BATCH_LANES + 0] = rows[0][j];
    block[j * BATCH_LANES + 1] = rows[1][j];
    block[j * BATCH_LANES + 2] = rows[2][j];
    block[j * BATCH_LANES + 3] = rows[3][j];
  }
}

static void from_block(const double* block, int32_t size, double* const* rows) {
  int32_t j;
  for (j = 0; j < size; ++j) {
    rows[0][j] = block[j * BATCH_LANES + 0];
    rows[1][j] = block[j * BATCH_LANES + 1];
    rows[2][j] = block[j * BATCH_LANES + 2];
    rows[3][j] = block[j * BATCH_LANES + 3];
  }
}

/* Rows r .. r + BATCH_LANES through the lane kernel: the rows' inputs transposed into
 * blocks, the blocks' outputs back into the rows */
static void lanes_block(const batch_call* c, cs_rows* k, int64_t r, int64_t rows,
                        double* buf) {
  const double* arg[BATCH_IO];
  double* res[BATCH_IO];
  const double* src[BATCH_LANES];
  double* dst[BATCH_LANES];
  double cs[BATCH_LANES][CS_BUF];
  double* at = buf;
  int32_t i, l;
  for (i = 0; i < c->n_in; ++i) {
    const int32_t size = c->in_size[i];
    if (i == c->cs_slot) {
      for (l = 0; l < BATCH_LANES; ++l) {
        row_cs(c, k, r + l, rows, cs[l]);
        src[l] = cs[l];
      }
      to_block(src, size, at);
    } else if (c->in[i]) {
      for (l = 0; l < BATCH_LANES; ++l) src[l] = c->in[i] + (r + l) * c->in_stride[i];
      to_block(src, size, at);
    } else {
      memset(at, 0, (size_t)size * BATCH_LANES * sizeof(double));
    }
    arg[i] = at;
    at += size * BATCH_LANES;
  }
  for (i = 0; i < c->n_out; ++i) {
    res[i] = at;
    at += c->out_size[i] * BATCH_LANES;
  }
  c->lanes(arg, res);
  for (i = 0; i < c->n_out; ++i) {
    if (!c->out[i]) continue;
    for (l = 0; l < BATCH_LANES; ++l) dst[l] = c->out[i] + (r + l) * c->out_stride[i];
    from_block(res[i], c->out_size[i], dst);
  }
}

/* Rows BATCH_LANES at a time through the lane kernel where the package has one, the
 * rest (and every row of a kernel without) one at a time. */
int64_t batch_run(const batch_call* c, int64_t rows) {
  cs_rows k;
  int64_t r = 0;
  int32_t i;
  if (c->n_in > BATCH_IO || c->n_out > BATCH_IO) return 1;
  cs_rows_init(c, &k);
  if (rows >= BATCH_LANES && lanes_fit(c)) {
    double buf[LANE_BUF];
    for (; r + BATCH_LANES <= rows; r += BATCH_LANES) lanes_block(c, &k, r, rows, buf);
  }
  for (; r < rows; ++r) {
    for (i = 0; i < c->n_in; ++i) c->arg[i] = c->in[i] ? c->in[i] + r * c->in_stride[i] : 0;
    if (c->cs_slot >= 0) {
      row_cs(c, &k, r, rows, c->cs);
      c->arg[c->cs_slot] = c->cs;
    }
    for (i = 0; i < c->n_out; ++i) c->res[i] = c->out[i] + r * c->out_stride[i];
    if (c->f(c->arg, c->res, c->iw, c->w, 0)) return r + 1;
  }
  return 0;
}

/* The threads take BATCH_CHUNK rows at a time from a shared counter until none are
 * left, the calling thread among them: on a machine whose cores are shared (a VM, a
 * busy host) a thread that is held up leaves its rows to the others, where equal
 * shares would wait for the slowest. */
#define BATCH_CHUNK 1024
#define BATCH_THREADS 64

typedef struct {
  pthread_mutex_t lock;
  int64_t next, rows, bad; /* bad: 1 + the first row refused, 0 if none */
} batch_queue;

typedef struct {
  batch_call call; /* with this thread's work arrays */
  batch_queue* queue;
} batch_part;

static void* batch_worker(void* arg) {
  batch_part* part = (batch_part*)arg;
  batch_queue* q = part->queue;
  for (;;) {
    batch_call c = part->call;
    int64_t first, rows, bad;
    int32_t i;
    pthread_mutex_lock(&q->lock);
    first = q->next;
    q->next += BATCH_CHUNK;
    pthread_mutex_unlock(&q->lock);
    if (first >= q->rows) break;
    rows = q->rows - first < BATCH_CHUNK ? q->rows - first : BATCH_CHUNK;
    for (i = 0; i < c.n_in; ++i)
      if (c.in[i]) c.in[i] += first * c.in_stride[i];
    for (i = 0; i < c.n_out; ++i) c.out[i] += first * c.out_stride[i];
    bad = batch_run(&c, rows);
    if (bad) {
      pthread_mutex_lock(&q->lock);
      if (!q->bad || bad + first < q->bad) q->bad = bad + first;
      pthread_mutex_unlock(&q->lock);
    }
  }
  return NULL;
}

int64_t batch_run_threads(const batch_call* c, int64_t rows, int32_t threads,
                          const int32_t* sz) {
  pthread_t id[BATCH_THREADS];
  batch_part part[BATCH_THREADS];
  void* mem[BATCH_THREADS];
  int started[BATCH_THREADS];
  batch_queue queue;
  int32_t t;
  size_t bytes;
  if (threads > BATCH_THREADS) threads = BATCH_THREADS;
  if (threads <= 1 || rows <= BATCH_CHUNK) return batch_run(c, rows);
  if (pthread_mutex_init(&queue.lock, NULL)) return batch_run(c, rows);
  queue.next = 0;
  queue.rows = rows;
  queue.bad = 0;
  /* each helper thread's arg, res (pointers), iw (int), w and cs (double) in one block */
  bytes = (size_t)sz[0] * sizeof(double*) + (size_t)sz[1] * sizeof(double*) +
          (size_t)sz[2] * sizeof(int) + ((size_t)sz[3] + 2u * (size_t)c->nq + 1u) *
          sizeof(double) + 64u;
  part[0].call = *c; /* the calling thread: the caller's work arrays */
  part[0].queue = &queue;
  for (t = 1; t < threads; ++t) {
    char* block;
    started[t] = 0;
    mem[t] = malloc(bytes);
    if (!mem[t]) continue; /* no memory: one thread fewer */
    block = (char*)mem[t];
    part[t].call = *c;
    part[t].queue = &queue;
    part[t].call.w = (double*)block;
    block += ((size_t)sz[3] + 2u * (size_t)c->nq + 1u) * sizeof(double);
    part[t].call.cs = part[t].call.w + sz[3];
    part[t].call.arg = (const double**)(void*)block;
    block += (size_t)sz[0] * sizeof(double*);
    part[t].call.res = (double**)(void*)block;
    block += (size_t)sz[1] * sizeof(double*);
    part[t].call.iw = (int*)(void*)block;
    started[t] = pthread_create(&id[t], NULL, batch_worker, &part[t]) == 0;
  }
  batch_worker(&part[0]);
  for (t = 1; t < threads; ++t) {
    if (started[t]) pthread_join(id[t], NULL);
    free(mem[t]);
  }
  pthread_mutex_destroy(&queue.lock);
  return queue.bad;
}
