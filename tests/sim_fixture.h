/* Fixtures shared by the simulator tests (test_sim, test_sim_ledger, test_annulus_cauchy, ...):
 * test materials, the shipped scenes, the capacitance oracle, the ledger's scale. */
#ifndef DEAP_TEST_SIM_FIXTURE_H
#define DEAP_TEST_SIM_FIXTURE_H

#include "testutil.h"
#include "deapfit/sim.h"
#include "sim_result_internal.h"

#include <math.h>
#include <stdio.h>

/* Synthetic test material (not literature): a stiffening Yeoh law and three Prony terms, one fast
 * enough to be relaxed at 1 Hz, one active, one frozen. */
static inline deap_material visco(void) {
  return (deap_material){.C10 = 2.5e4, .C20 = -100, .C30 = 2, .n_prony = 3,
                         .g = {0.3, 0.2, 0.2}, .tau = {1e-4, 0.3, 1e4}};
}
static inline deap_material elastic(void) {
  return (deap_material){.C10 = 2.5e4, .C20 = -100, .C30 = 2, .n_prony = 0};
}
static inline deap_material neo_hookean(double mu) {
  return (deap_material){.C10 = mu / 2, .C20 = 0, .C30 = 0, .n_prony = 0};
}

static inline void scene_path(const char *name, char *buf, size_t n) {
  snprintf(buf, n, "%s/datasets/scenes/%s", DEAP_SOURCE_DIR, name);
}

static inline void read_scene(const char *name, deap_scene *s) {
  char path[1024];
  scene_path(name, path, sizeof path);
  deap_error e;
  deap_error_clear(&e);
  const int rc = deap_scene_read(path, NULL, s, &e);
  if (rc) fail_msg("reading %s: %s (%s)", path, e.message, e.column_name);
}

static inline double cap_oracle(const deap_scene *s, double l) {
  return 8.8541878128e-12 * s->permittivity * pow(s->side_m * l * l, 2) / s->thickness_m;
}

/* The largest term of the energy ledger (J): the scale its closure is judged against. */
static inline double largest_ledger_term(const deap_sim_result *r) {
  const double t[] = {r->work_in_J, r->energy_converted_J, r->actuation_energy_J,
                      r->dissipated_J, r->snap_loss_J, r->elastic_change_J, r->kinetic_change_J};
  double m = 0;
  for (size_t i = 0; i < sizeof t / sizeof t[0]; i++) m = fmax(m, fabs(t[i]));
  return m;
}

#endif
