/* Micro-benchmark of deap_qlv_stress, the inner loop of every viscoelastic fit: ns per row with
 * and without the Jacobian, n = 90,000 rows (the largest shared relaxation file), K = 3 terms,
 * on a ramp-and-hold history shaped like the real files. Two time axes: an exactly uniform one,
 * and time stamps rounded to 4 decimals as read from the files (a nominally constant step whose
 * differences differ in the last digits). Not run by the test suite.
 * Usage: bench_qlv [repeats] */
#define _POSIX_C_SOURCE 200809L
#include "deapfit/model.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <sys/utsname.h>
#include <time.h>
#include <unistd.h>

static double now_s(void) {
  struct timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

/* Best of repeats (the least disturbed run), in ns per row. */
static double bench(const deap_material *mat, const double *time, const double *stretch, size_t n,
                    double *stress, double *jac, int repeats, double *checksum) {
  double best = INFINITY;
  for (int r = 0; r < repeats; r++) {
    const double t0 = now_s();
    if (deap_qlv_stress(mat, DEAP_MODE_UNIAXIAL, time, stretch, n, stress, jac) != 0) return NAN;
    const double t1 = now_s();
    if (t1 - t0 < best) best = t1 - t0;
    *checksum += stress[n - 1] + (jac ? jac[n * 9 - 1] : 0.0);
  }
  return 1e9 * best / (double)n;
}

int main(int argc, char **argv) {
  const int repeats = argc > 1 ? atoi(argv[1]) : 50;
  const size_t n = 90000;
  const double dt = 0.02, ramp = 2.0, peak = 1.5; /* s, s, - : ramp at 0.25 1/s, then hold */
  double *time = malloc(n * sizeof *time), *time_text = malloc(n * sizeof *time);
  double *stretch = malloc(n * sizeof *stretch), *stress = malloc(n * sizeof *stress);
  double *jac = malloc(n * 9 * sizeof *jac);
  if (!time || !time_text || !stretch || !stress || !jac) return 1;
  for (size_t i = 0; i < n; i++) {
    time[i] = dt * (double)i;
    time_text[i] = round(time[i] * 1e4) / 1e4;
    const double t = time[i] < ramp ? time[i] : ramp;
    stretch[i] = 1.0 + (peak - 1.0) * t / ramp;
  }
  const deap_material mat = {.C10 = 2.0e4, .C20 = -150.0, .C30 = 8.0, .n_prony = 3,
                             .g = {0.3, 0.25, 0.2}, .tau = {0.8, 12.0, 300.0}};

  struct utsname u;
  if (uname(&u) == 0) printf("machine: %s %s %s %s\n", u.sysname, u.release, u.version, u.machine);
  printf("nproc: %ld (single-threaded benchmark)\n", sysconf(_SC_NPROCESSORS_ONLN));
  printf("n = %zu rows, K = %d Prony terms, best of %d runs\n", n, mat.n_prony, repeats);

  double sum = 0.0;
  const struct {
    const char *name;
    const double *time;
  } axes[] = {{"uniform time axis", time}, {"4-decimal time stamps", time_text}};
  for (size_t a = 0; a < sizeof axes / sizeof axes[0]; a++) {
    const double plain = bench(&mat, axes[a].time, stretch, n, stress, NULL, repeats, &sum);
    const double with_jac = bench(&mat, axes[a].time, stretch, n, stress, jac, repeats, &sum);
    printf("%-22s stress only: %6.2f ns/row (%.3f ms per evaluation)\n", axes[a].name, plain,
           plain * (double)n * 1e-6);
    printf("%-22s with Jacobian: %6.2f ns/row (%.3f ms per evaluation)\n", axes[a].name,
           with_jac, with_jac * (double)n * 1e-6);
  }
  printf("(checksum %.6g)\n", sum);
  free(time);
  free(time_text);
  free(stretch);
  free(stress);
  free(jac);
  return 0;
}
