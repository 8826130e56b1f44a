/* Benchmark of the generator cycle simulator: one quasi-static cycle, one dynamic viscoelastic
 * cycle, and a speed-against-error table over integrator, tolerance and fidelity (the error of
 * the energy converted against a tight reference), with the observed order of the error in the
 * tolerance. Usage: bench_sim [REPEATS]   (built with the project; not run by the tests) */
#define _POSIX_C_SOURCE 200809L
#include "deapfit/sim.h"
#include "sim_result_internal.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/utsname.h>
#include <time.h>
#include <unistd.h>

static double now(void) {
  struct timespec t;
  clock_gettime(CLOCK_MONOTONIC, &t);
  return t.tv_sec + 1e-9 * t.tv_nsec;
}

static void machine(void) {
  struct utsname u;
  if (uname(&u) == 0) printf("machine: %s %s %s %s\n", u.sysname, u.release, u.machine, u.nodename);
  printf("cpus online: %ld\n", sysconf(_SC_NPROCESSORS_ONLN));
  FILE *f = fopen("/proc/cpuinfo", "r");
  if (f) {
    char line[512];
    while (fgets(line, sizeof line, f))
      if (!strncmp(line, "model name", 10)) {
        printf("cpu: %s", strchr(line, ':') ? strchr(line, ':') + 2 : line);
        break;
      }
    fclose(f);
  }
}

/* Synthetic benchmark materials (not literature): the test suite's stiffening Yeoh law, alone and
 * with two Prony terms in the cycle's time range (0.3 s and 3 s) plus a frozen one (1e4 s). */
static const deap_material yeoh = {.C10 = 2.5e4, .C20 = -100, .C30 = 2, .n_prony = 0};
static const deap_material visco = {.C10 = 2.5e4, .C20 = -100, .C30 = 2, .n_prony = 3,
                                    .g = {0.3, 0.2, 0.2}, .tau = {0.3, 3.0, 1e4}};

typedef struct timing {
  double us;
  deap_sim_result r;
  int rc;
} timing;

static timing time_it(const deap_material *m, const deap_scene *s, const deap_sim_options *o,
                      int reps) {
  /* best of 5 batches: the machine is shared, the minimum is the reproducible figure */
  timing t = {.us = INFINITY};
  deap_error e;
  for (int b = 0; b < 5; b++) {
    const double t0 = now();
    for (int i = 0; i < reps; i++) t.rc = deap_simulate(m, s, o, &t.r, &e);
    const double us = (now() - t0) / reps * 1e6;
    if (us < t.us) t.us = us;
  }
  if (t.rc) fprintf(stderr, "bench_sim: %s\n", e.message);
  return t;
}

int main(int argc, char **argv) {
  const int reps = argc > 1 ? atoi(argv[1]) : 200;
  machine();
  deap_scene s;
  deap_scene_default(&s);
  printf("scene: %s (default scene), 1 Hz\n\n", s.name);

  deap_sim_options o = deap_sim_default_options();
  o.dynamics = DEAP_DYNAMICS_QUASI_STATIC;
  printf("One quasi-static cycle (deap_simulate, includes planning, pull-in and bounds):\n");
  const int steps[] = {64, 200, 20};
  for (size_t i = 0; i < sizeof steps / sizeof steps[0]; i++) {
    o.qs_steps = steps[i];
    timing t = time_it(&yeoh, &s, &o, reps);
    printf("  Yeoh, %3d steps/phase      %9.1f us   E = %.9g J\n", steps[i], t.us,
           t.r.energy_converted_J);
  }
  o.qs_steps = 64;
  timing tv = time_it(&visco, &s, &o, reps / 4 + 1);
  printf("  Yeoh+Prony,  64 steps/phase %8.1f us   E = %.9g J (%d terms integrated)\n", tv.us,
         tv.r.energy_converted_J, tv.r.n_prony_kept);

  printf("\nOne dynamic viscoelastic cycle (full model, 3 Prony terms, mass = film mass):\n");
  deap_sim_options d = deap_sim_default_options();
  d.full = 1;
  const char *ints[] = {"explicit", "rkf45", "implicit", "bsimp"};
  for (size_t i = 0; i < 4; i++) {
    d.integrator = ints[i];
    d.rtol = 1e-8;
    timing t = time_it(&visco, &s, &d, reps / 50 + 1);
    printf("  %-9s rtol 1e-8  %9.1f us   steps %6ld  rhs %7ld  E = %.9g J\n", ints[i], t.us,
           t.r.steps, t.r.rhs_evals, t.r.energy_converted_J);
  }

  /* reference: full, rk8pd, tight tolerance */
  d.integrator = "explicit";
  d.rtol = 1e-12;
  d.atol = 1e-14;
  timing ref = time_it(&visco, &s, &d, 1);
  const double Eref = ref.r.energy_converted_J;
  printf("\nSpeed against error (reference: full model, rk8pd, rtol 1e-12: E = %.12g J)\n", Eref);
  printf("| integrator | fidelity | rtol | time (us) | steps | rel. error of E | order |\n");
  printf("|---|---|---|---|---|---|---|\n");
  const char *all[] = {"rk8pd", "rkf45", "msbdf", "bsimp", "rk4imp"};
  const double tols[] = {1e-4, 1e-6, 1e-8, 1e-10};
  for (size_t i = 0; i < 5; i++) {
    double prev_err = NAN, prev_tol = NAN;
    for (size_t j = 0; j < 4; j++) {
      deap_sim_options x = deap_sim_default_options();
      x.full = 1;
      x.integrator = all[i];
      x.rtol = tols[j];
      x.atol = tols[j] * 1e-2;
      timing t = time_it(&visco, &s, &x, 1);
      const double err = fabs(t.r.energy_converted_J - Eref) / fabs(Eref);
      char order[32] = "";
      if (j > 0 && err > 0 && prev_err > 0)
        snprintf(order, sizeof order, "%.2f", log(err / prev_err) / log(tols[j] / prev_tol));
      printf("| %s | full | %.0e | %.0f | %ld | %.3g | %s |\n", all[i], tols[j], t.us, t.r.steps,
             err, order);
      prev_err = err;
      prev_tol = tols[j];
    }
  }
  const int qsn[] = {25, 50, 100, 200, 400, 800};
  double prev = NAN;
  for (size_t j = 0; j < sizeof qsn / sizeof qsn[0]; j++) {
    deap_sim_options x = deap_sim_default_options();
    x.dynamics = DEAP_DYNAMICS_QUASI_STATIC;
    x.qs_steps = qsn[j];
    timing t = time_it(&visco, &s, &x, 2);
    const double err = fabs(t.r.energy_converted_J - Eref) / fabs(Eref);
    char order[32] = "";
    if (j > 0 && err > 0 && prev > 0)
      snprintf(order, sizeof order, "%.2f (in steps)", -log(err / prev) / log((double)qsn[j] / qsn[j - 1]));
    printf("| quasi-static %d steps | reduced | - | %.0f | %ld | %.3g (bound %.2g) | %s |\n", qsn[j],
           t.us, t.r.steps, err, t.r.error_bound_J / fabs(Eref), order);
    prev = err;
  }
  deap_sim_options x = deap_sim_default_options();
  timing t = time_it(&visco, &s, &x, 2);
  printf("| auto (reduced) | %s | 1e-08 | %.0f | %ld | %.3g (bound %.2g) | |\n",
         t.r.quasi_static ? "quasi-static" : "dynamic", t.us, t.r.steps,
         fabs(t.r.energy_converted_J - Eref) / fabs(Eref), t.r.error_bound_J / fabs(Eref));
  return 0;
}
