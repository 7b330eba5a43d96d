/* Bare C loop over the generated RK4 step, for `python -m runtime.benchmark`.
 *
 * Usage: step_loop INPUTS OUTPUT REPS
 * INPUTS (binary, little-endian): int64 n_in, int64 size[n_in], int64 per_step[n_in],
 * int64 n_steps, then for each input with per_step = 0 its size doubles (x first: the
 * initial state), then n_steps blocks holding, in input order, every per-step input.
 * Writes the final state to OUTPUT and prints one elapsed time [s] per repetition.
 */
#define _POSIX_C_SOURCE 199309L
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

typedef long long casadi_int;
int STEP(const double** arg, double** res, casadi_int* iw, double* w, int mem);
int STEP_WORK(casadi_int* sz_arg, casadi_int* sz_res, casadi_int* sz_iw, casadi_int* sz_w);

static double now(void) {
  struct timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return ts.tv_sec + 1e-9 * ts.tv_nsec;
}

static void read_or_die(void* p, size_t size, size_t n, FILE* f) {
  if (fread(p, size, n, f) != n) { fprintf(stderr, "step_loop: short input file\n"); exit(2); }
}

int main(int argc, char** argv) {
  if (argc != 4) { fprintf(stderr, "usage: step_loop INPUTS OUTPUT REPS\n"); return 2; }
  FILE* f = fopen(argv[1], "rb");
  if (!f) { perror(argv[1]); return 2; }
  long long n_in, n_steps;
  read_or_die(&n_in, 8, 1, f);
  long long* size = malloc(n_in * 8);
  long long* per_step = malloc(n_in * 8);
  read_or_die(size, 8, n_in, f);
  read_or_die(per_step, 8, n_in, f);
  read_or_die(&n_steps, 8, 1, f);
  double** fixed = malloc(n_in * sizeof(double*));
  long long block = 0;
  for (long long i = 0; i < n_in; ++i) {
    fixed[i] = NULL;
    if (per_step[i]) { block += size[i]; continue; }
    fixed[i] = malloc(size[i] * 8);
    read_or_die(fixed[i], 8, size[i], f);
  }
  double* steps = malloc(n_steps * block * 8);
  read_or_die(steps, 8, n_steps * block, f);
  fclose(f);

  casadi_int sz_arg, sz_res, sz_iw, sz_w;
  STEP_WORK(&sz_arg, &sz_res, &sz_iw, &sz_w);
  const double** arg = calloc(sz_arg, sizeof(double*));
  double** res = calloc(sz_res, sizeof(double*));
  casadi_int* iw = malloc((sz_iw + 1) * sizeof(casadi_int));
  double* w = malloc((sz_w + 1) * sizeof(double));
  long long n_x = size[0];
  double* x = malloc(n_x * 8);
  double* x_next = malloc(n_x * 8);
  int reps = atoi(argv[3]);
  for (int r = 0; r < reps; ++r) {
    memcpy(x, fixed[0], n_x * 8);
    double start = now();
    for (long long k = 0; k < n_steps; ++k) {
      const double* p = steps + k * block;
      arg[0] = x;
      for (long long i = 1; i < n_in; ++i) {
        if (per_step[i]) { arg[i] = p; p += size[i]; } else { arg[i] = fixed[i]; }
      }
      res[0] = x_next;
      if (STEP(arg, res, iw, w, 0)) { fprintf(stderr, "step_loop: step failed\n"); return 1; }
      memcpy(x, x_next, n_x * 8);
    }
    printf("%.9f\n", now() - start);
  }
  FILE* o = fopen(argv[2], "wb");
  if (!o) { perror(argv[2]); return 2; }
  fwrite(x, 8, n_x, o);
  fclose(o);
  return 0;
}
