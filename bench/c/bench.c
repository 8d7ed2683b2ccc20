/* Host timing harness for generated code, loaded by name with dlopen (any robot).
 *
 *   bench kernel LIB NAME CALLS REAL            ns per call of a CasADi-convention kernel
 *   bench ctrl LIB ROBOT CONFIG INPUTS REPS REAL  ns per controller step
 *
 * REAL is 8 (double build) or 4 (float build). CONFIG holds the raw bytes of the
 * config struct (written by bench/sil.py through ctypes, same host ABI); INPUTS holds
 * float64 records [q, q_dot, x, x_dot, x_d, x_dot_d, x_ddot_d] from a SIL run.
 * Prints one JSON object. Host-only code: malloc and stdio are fine here.
 */
#define _POSIX_C_SOURCE 200809L
#include <dlfcn.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

typedef int (*kernel_fn)(const void**, void**, int*, void*, int);
typedef int (*work_fn)(int*, int*, int*, int*);

static double now(void) {
  struct timespec t;
  clock_gettime(CLOCK_MONOTONIC, &t);
  return (double)t.tv_sec + 1e-9 * (double)t.tv_nsec;
}

static void* sym(void* lib, const char* a, const char* b) {
  char name[256];
  void* p;
  snprintf(name, sizeof name, "%s%s", a, b);
  p = dlsym(lib, name);
  if (!p) {
    fprintf(stderr, "bench: no symbol %s\n", name);
    exit(2);
  }
  return p;
}

static void fill(void* buf, long n, int real, unsigned* seed) {
  long i;
  for (i = 0; i < n; ++i) {
    double v = ((double)(rand_r(seed) % 20001) / 10000.0) - 1.0;
    if (real == 8) ((double*)buf)[i] = v;
    else ((float*)buf)[i] = (float)v;
  }
}

static int kernel(void* lib, const char* name, long calls, int real) {
  work_fn work = (work_fn)sym(lib, name, "_work");
  kernel_fn f = (kernel_fn)sym(lib, name, "");
  int (*n_in)(void) = (int (*)(void))sym(lib, name, "_n_in");
  int (*n_out)(void) = (int (*)(void))sym(lib, name, "_n_out");
  const int* (*sp_in)(int) = (const int* (*)(int))sym(lib, name, "_sparsity_in");
  const int* (*sp_out)(int) = (const int* (*)(int))sym(lib, name, "_sparsity_out");
  int sz_arg, sz_res, sz_iw, sz_w, i;
  long k;
  unsigned seed = 1;
  const void** arg;
  void** res;
  int* iw;
  void* w;
  double t0, t1, sink = 0;
  work(&sz_arg, &sz_res, &sz_iw, &sz_w);
  arg = calloc((size_t)sz_arg + 1, sizeof *arg);
  res = calloc((size_t)sz_res + 1, sizeof *res);
  iw = calloc((size_t)sz_iw + 1, sizeof *iw);
  w = calloc((size_t)sz_w + 1, (size_t)real);
  for (i = 0; i < n_in(); ++i) {
    const int* sp = sp_in(i); /* dense: nrow, ncol, ... */
    long len = (long)sp[0] * sp[1];
    void* buf = calloc((size_t)len + 1, (size_t)real);
    fill(buf, len, real, &seed);
    arg[i] = buf;
  }
  for (i = 0; i < n_out(); ++i) {
    const int* sp = sp_out(i);
    res[i] = calloc((size_t)sp[0] * (size_t)sp[1] + 1, (size_t)real);
  }
  for (k = 0; k < calls / 10 + 1; ++k) f(arg, res, iw, w, 0); /* warm up */
  t0 = now();
  for (k = 0; k < calls; ++k) {
    f(arg, res, iw, w, 0);
  }
  t1 = now();
  sink = real == 8 ? ((double*)res[0])[0] : (double)((float*)res[0])[0];
  printf("{\"kernel\": \"%s\", \"calls\": %ld, \"ns_per_call\": %.2f, \"sink\": %g}\n", name,
         calls, 1e9 * (t1 - t0) / (double)calls, sink);
  return 0;
}

static void* slurp(const char* path, long* size) {
  FILE* f = fopen(path, "rb");
  void* buf;
  if (!f) {
    fprintf(stderr, "bench: cannot open %s\n", path);
    exit(2);
  }
  fseek(f, 0, SEEK_END);
  *size = ftell(f);
  fseek(f, 0, SEEK_SET);
  buf = malloc((size_t)*size + 1);
  if (fread(buf, 1, (size_t)*size, f) != (size_t)*size) exit(2);
  fclose(f);
  return buf;
}

static int ctrl(void* lib, const char* robot, const char* cfg_path, const char* in_path,
                long reps, int real) {
  unsigned (*sizeof_state)(void) = (unsigned (*)(void))sym(lib, robot, "_ctrl_sizeof_state");
  unsigned short (*init)(void*, const void*) =
      (unsigned short (*)(void*, const void*))sym(lib, robot, "_ctrl_init");
  long cfg_size, in_size, records, r, k, width, i;
  void* cfg = slurp(cfg_path, &cfg_size);
  double* in = slurp(in_path, &in_size);
  void* state = calloc(1, sizeof_state());
  char* conv;
  double t0, t1;
  unsigned flags_or = 0;
  /* the step takes real scalars and pointers: call through the right prototype */
  typedef unsigned short (*step_d)(void*, double, const double*, const double*, const double*,
                                   const double*, const double*, const double*, const double*,
                                   double*);
  typedef unsigned short (*step_f)(void*, float, const float*, const float*, const float*,
                                   const float*, const float*, const float*, const float*,
                                   float*);
  void* step = sym(lib, robot, "_ctrl_step");
  int n = atoi(getenv("BENCH_N")), m = atoi(getenv("BENCH_M"));
  width = 2L * n + 5L * m;
  records = in_size / (long)sizeof(double) / width;
  conv = malloc((size_t)(in_size / 8 * real) + 1);
  for (i = 0; i < records * width; ++i) {
    if (real == 8) ((double*)conv)[i] = in[i];
    else ((float*)conv)[i] = (float)in[i];
  }
  if (init(state, cfg) != 0) {
    fprintf(stderr, "bench: controller rejected the config\n");
    return 2;
  }
  t0 = now();
  for (k = 0; k < reps; ++k) {
    for (r = 0; r < records; ++r) {
      if (real == 8) {
        double* p = (double*)conv + r * width;
        double tau[64];
        flags_or |= ((step_d)step)(state, 0.0, p, p + n, p + 2 * n, p + 2 * n + m,
                                    p + 2 * n + 2 * m, p + 2 * n + 3 * m, p + 2 * n + 4 * m, tau);
      } else {
        float* p = (float*)conv + r * width;
        float tau[64];
        flags_or |= ((step_f)step)(state, 0.0f, p, p + n, p + 2 * n, p + 2 * n + m,
                                    p + 2 * n + 2 * m, p + 2 * n + 3 * m, p + 2 * n + 4 * m, tau);
      }
    }
  }
  t1 = now();
  printf("{\"steps\": %ld, \"ns_per_step\": %.2f, \"flags_or\": %u}\n", reps * records,
         1e9 * (t1 - t0) / (double)(reps * records), flags_or);
  return 0;
}

int main(int argc, char** argv) {
  void* lib;
  if (argc < 2) {
    fprintf(stderr, "usage: bench kernel LIB NAME CALLS REAL | ctrl LIB ROBOT CFG IN REPS REAL\n");
    return 2;
  }
  lib = dlopen(argv[2], RTLD_NOW);
  if (!lib) {
    fprintf(stderr, "bench: %s\n", dlerror());
    return 2;
  }
  if (strcmp(argv[1], "kernel") == 0 && argc == 6)
    return kernel(lib, argv[3], atol(argv[4]), atoi(argv[5]));
  if (strcmp(argv[1], "ctrl") == 0 && argc == 8)
    return ctrl(lib, argv[3], argv[4], argv[5], atol(argv[6]), atoi(argv[7]));
  fprintf(stderr, "bench: bad arguments\n");
  return 2;
}
