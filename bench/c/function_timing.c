/* Per-call time of one generated CasADi function in a built library, with given inputs.
 *
 *   function_timing LIBRARY FUNCTION CALLS < inputs
 *
 * inputs: the function's inputs as raw doubles, each input's nonzeros in order (bench/run.py
 * writes them). Prints one JSON object: the median and minimum of CALLS calls, each timed on
 * its own, less the timer's own cost, in ns. */
#define _POSIX_C_SOURCE 200809L
#include <dlfcn.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "clock.h"

typedef long long int casadi_int;
typedef int (*eval_t)(const double **arg, double **res, casadi_int *iw, double *w, int mem);
typedef int (*work_t)(casadi_int *sz_arg, casadi_int *sz_res, casadi_int *sz_iw, casadi_int *sz_w);
typedef casadi_int (*count_t)(void);
typedef const casadi_int *(*sparsity_t)(casadi_int i);

/* dlsym's object pointer copied into a function pointer: the conversion POSIX allows, which ISO C's
 * cast does not. */
static void bind(void *lib, const char *fn, const char *suffix, void *out, size_t size) {
  char name[512];
  void *s;
  snprintf(name, sizeof name, "%s%s", fn, suffix);
  s = dlsym(lib, name);
  if (!s || size != sizeof s) {
    fprintf(stderr, "function_timing: the library has no symbol %s\n", name);
    exit(2);
  }
  memcpy(out, &s, size);
}

/* CasADi's compressed pattern: nrow, ncol, then 1 for a dense one, else colind (from 0) and rows. */
static casadi_int nnz(const casadi_int *sp) { return sp[2] == 1 ? sp[0] * sp[1] : sp[2 + sp[1]]; }

int main(int argc, char **argv) {
  void *lib;
  eval_t eval;
  work_t work;
  count_t count_in, count_out;
  sparsity_t sparsity_in, sparsity_out;
  casadi_int sz_arg, sz_res, sz_iw, sz_w, n_in, n_out, i, k;
  const double **arg;
  double **res, *w, *t, overhead;
  casadi_int *iw;
  long calls;
  if (argc != 4) {
    fprintf(stderr, "usage: function_timing LIBRARY FUNCTION CALLS < inputs\n");
    return 2;
  }
  lib = dlopen(argv[1], RTLD_NOW | RTLD_LOCAL);
  if (!lib) {
    fprintf(stderr, "function_timing: %s\n", dlerror());
    return 2;
  }
  calls = atol(argv[3]);
  bind(lib, argv[2], "", &eval, sizeof eval);
  bind(lib, argv[2], "_work", &work, sizeof work);
  bind(lib, argv[2], "_n_in", &count_in, sizeof count_in);
  bind(lib, argv[2], "_n_out", &count_out, sizeof count_out);
  bind(lib, argv[2], "_sparsity_in", &sparsity_in, sizeof sparsity_in);
  bind(lib, argv[2], "_sparsity_out", &sparsity_out, sizeof sparsity_out);
  work(&sz_arg, &sz_res, &sz_iw, &sz_w);
  n_in = count_in();
  n_out = count_out();
  arg = calloc((size_t)sz_arg, sizeof *arg);
  res = calloc((size_t)sz_res, sizeof *res);
  iw = calloc((size_t)sz_iw + 1, sizeof *iw);
  w = calloc((size_t)sz_w + 1, sizeof *w);
  t = malloc((size_t)calls * sizeof *t);
  for (i = 0; i < n_in; ++i) {
    casadi_int n = nnz(sparsity_in(i));
    double *v = malloc((size_t)n * sizeof *v);
    if (fread(v, sizeof *v, (size_t)n, stdin) != (size_t)n) {
      fprintf(stderr, "function_timing: input %lld needs %lld doubles\n", i, n);
      return 2;
    }
    arg[i] = v;
  }
  for (i = 0; i < n_out; ++i)
    res[i] = malloc((size_t)nnz(sparsity_out(i)) * sizeof(double) + 8);
  for (k = 0; k < 1000; ++k) eval(arg, res, iw, w, 0); /* warm the caches */
  overhead = now_ns();
  for (k = 0; k < 1000; ++k) (void)now_ns();
  overhead = (now_ns() - overhead) / 1000.0;
  for (k = 0; k < calls; ++k) {
    double t0 = now_ns();
    eval(arg, res, iw, w, 0);
    t[k] = now_ns() - t0 - overhead;
  }
  qsort(t, (size_t)calls, sizeof *t, cmp);
  printf("{\"median_ns\": %.1f, \"min_ns\": %.1f, \"calls\": %ld}\n", t[calls / 2], t[0], calls);
  return 0;
}
