/* The SIL closed loop in C: the generated controller against the generated plant step for
 * many periods per call, logging into the caller's arrays. The same operations in the
 * same order as hil_runner/loop/pyloop.py's run() (for a run without sensor noise, encoder
 * quantisation or a Python plant), so the two give the same numbers bit for bit.
 *
 * Built by hil_runner.loop.cloop with -DROBOT=<name> and the package's headers on the path;
 * CTRL_HEADER names controller.h or controller_float.h, CTRL its API's prefix (<name> or
 * <name>_float). */
#include <math.h>
#include <stddef.h>
#include <stdint.h>

#include CTRL_HEADER

/* the largest joint and task-coordinate count the loop's buffers hold: loop/cloop.py's
 * MAX_DIM, passed by its build */
#ifndef MAX_DIM
#error "build with -DMAX_DIM=<n> (loop/cloop.py does)"
#endif

#define CAT2(a, b) a##b
#define CAT(a, b) CAT2(a, b)
#define R(x) CAT(ROBOT, x)
#ifndef CTRL
#define CTRL ROBOT
#endif
#define C(x) CAT(CTRL, x)

typedef C(_real) real;

typedef struct {
  /* sizes */
  int32_t n, m, p, nk;
  /* the trajectory: a circle in task coordinates i, j, the others held */
  int32_t axis_i, axis_j;
  double cx, cy, radius, omega;
  const double* hold; /* m values (0 where not held) */
  double ts, stop_position_error, payload_delta;
  const double* torque_limits; /* n, or NULL */
  const int32_t* position_axes; /* indices of x, y, z in the task */
  int32_t n_position_axes;
  /* the loop's state between calls */
  double* state;     /* 2n */
  double* x;         /* m */
  double* x_dot;     /* m */
  double err0;
  int32_t have_err0;
  int32_t k;         /* next step */
  /* outputs of the step that stopped the run: its tau */
  double* tau_out;   /* n */
  int32_t row0;      /* step L->k goes to log row L->k - row0 (a long run's chunk) */
} sil_loop_t;

/* c/plant.c: the plant over one period, by the package's plant_advance */
int32_t sil_plant(const double* state, const double* tau, double ts, double payload_delta,
                  double* next, double* x, double* x_dot, double* method);

static int32_t plant(sil_loop_t* L, const double* tau, double ts) {
  static double next[2 * MAX_DIM];
  double method[2];
  int32_t i;
  if (sil_plant(L->state, tau, ts, L->payload_delta, next, L->x, L->x_dot, method) != 0)
    return -1;
  for (i = 0; i < 2 * L->n; ++i) L->state[i] = next[i];
  return 0;
}

/* x(q0), x_dot(q0): the zero-length first step; -1 for sizes or a method the build
 * lacks */
int sil_loop_start(sil_loop_t* L) {
  static double zero[MAX_DIM];
  if (L->n > MAX_DIM || L->m > MAX_DIM) return -1;
  return plant(L, zero, 0.0);
}

/* Run up to `count` steps; rows go to the logs at row L->k - L->row0, err_log gets
 * each step's position error (the whole-run statistics of a long run come from it).
 * Returns 0 (count steps done), 1 (non-finite state or torque at step L->k: not logged),
 * 2 (position error grown past the bound at step L->k - 1: logged). */
int sil_loop_run(sil_loop_t* L, C(_ctrl_t)* ctrl, int32_t count, double* t_log,
                 double* q_log, double* qd_log, double* x_log, double* xd_log,
                 double* xdes_log, double* tau_log, uint16_t* flags_log, double* est_log,
                 double* err_log) {
  const int32_t n = L->n, m = L->m, est = L->p + L->nk + L->n;
  static real qr[MAX_DIM], qdr[MAX_DIM], xr[MAX_DIM], xdr[MAX_DIM], xd_r[MAX_DIM],
      xdd_r[MAX_DIM], xddd_r[MAX_DIM], taur[MAX_DIM];
  static double tau[MAX_DIM], x_d[MAX_DIM], x_dot_d[MAX_DIM], x_ddot_d[MAX_DIM];
  int32_t c, i;
  for (c = 0; c < count; ++c) {
    const int32_t k = L->k, row = L->k - L->row0;
    const double t = (double)k * L->ts;
    double cw, sw, total, err;
    uint16_t flags;
    /* the reference, as Circle.__call__ */
    for (i = 0; i < m; ++i) {
      x_d[i] = L->hold[i];
      x_dot_d[i] = 0.0;
      x_ddot_d[i] = 0.0;
    }
    cw = cos(L->omega * t);
    sw = sin(L->omega * t);
    x_d[L->axis_i] = L->cx + L->radius * cw;
    x_d[L->axis_j] = L->cy + L->radius * sw;
    x_dot_d[L->axis_i] = -L->radius * L->omega * sw;
    x_dot_d[L->axis_j] = L->radius * L->omega * cw;
    x_ddot_d[L->axis_i] = -L->radius * L->omega * L->omega * cw;
    x_ddot_d[L->axis_j] = -L->radius * L->omega * L->omega * sw;
    for (i = 0; i < n; ++i) {
      qr[i] = (real)L->state[i];
      qdr[i] = (real)L->state[n + i];
    }
    for (i = 0; i < m; ++i) {
      xr[i] = (real)L->x[i];
      xdr[i] = (real)L->x_dot[i];
      xd_r[i] = (real)x_d[i];
      xdd_r[i] = (real)x_dot_d[i];
      xddd_r[i] = (real)x_ddot_d[i];
    }
    flags = C(_ctrl_step)(ctrl, (real)t, qr, qdr, xr, xdr, xd_r, xdd_r, xddd_r, taur);
    for (i = 0; i < n; ++i) {
      double v = (double)taur[i];
      if (L->torque_limits) {
        const double lim = L->torque_limits[i];
        if (v < -lim) v = -lim;
        else if (v > lim) v = lim;
      }
      tau[i] = v;
      L->tau_out[i] = v;
    }
    /* one scalar test per step: a sum is finite only if every term is */
    total = 0.0;
    {
      double s1 = 0.0, s2 = 0.0, s3 = 0.0;
      for (i = 0; i < 2 * n; ++i) s1 += L->state[i];
      for (i = 0; i < m; ++i) s2 += L->x_dot[i];
      for (i = 0; i < n; ++i) s3 += tau[i];
      total = s1 + s2 + s3;
    }
    if (!isfinite(total)) return 1;
    err = 0.0;
    for (i = 0; i < L->n_position_axes; ++i) {
      const double d = L->x[L->position_axes[i]] - x_d[L->position_axes[i]];
      err += d * d;
    }
    err = sqrt(err);
    t_log[row] = t;
    err_log[row] = err;
    for (i = 0; i < n; ++i) {
      q_log[(long)row * n + i] = L->state[i];
      qd_log[(long)row * n + i] = L->state[n + i];
      tau_log[(long)row * n + i] = tau[i];
    }
    for (i = 0; i < m; ++i) {
      x_log[(long)row * m + i] = L->x[i];
      xd_log[(long)row * m + i] = L->x_dot[i];
      xdes_log[(long)row * m + i] = x_d[i];
    }
    flags_log[row] = flags;
    for (i = 0; i < L->p; ++i) est_log[(long)row * est + i] = (double)ctrl->a_d_hat[i];
    for (i = 0; i < L->nk; ++i) est_log[(long)row * est + L->p + i] = (double)ctrl->a_k_hat[i];
    for (i = 0; i < n; ++i) est_log[(long)row * est + L->p + L->nk + i] = (double)ctrl->s[i];
    L->k = k + 1;
    if (!L->have_err0) {
      L->err0 = err;
      L->have_err0 = 1;
    }
    if (err - L->err0 > L->stop_position_error) return 2;
    (void)plant(L, tau, L->ts); /* checked by sil_loop_start */
  }
  return 0;
}
