/* The getters of the opaque simulation and uncertainty results (src/sim_result_access.c,
 * src/uq_result_access.c) against the private layouts they read: every field is filled with a
 * distinct value and each getter must return exactly its own field (a getter reading a
 * neighbouring field, or a quantity table entry pointing at the wrong one, fails here). */
#include "testutil.h"
#include "sim_result_internal.h"
#include "uq_result_internal.h"

#include <math.h>
#include <string.h>

/* Each double field its own value 1.5, 2.5, ...; each integer field its own value. */
static void fill_sim(deap_sim_result *r) {
  memset(r, 0, sizeof *r);
  double v = 1.5;
  double *d[] = {&r->stretch_max, &r->stretch_min, &r->capacitance_max_F, &r->capacitance_min_F,
                 &r->charge_moved_C, &r->voltage_max_V, &r->energy_converted_J,
                 &r->actuation_energy_J, &r->actuation_J, &r->leakage_loss_J, &r->series_loss_J,
                 &r->losses_J, &r->energy_net_J, &r->energy_harvested_J,
                 &r->energy_paper_convention_J, &r->mass_for_density_kg,
                 &r->energy_density_J_per_kg, &r->power_W, &r->work_in_J, &r->dissipated_J,
                 &r->snap_loss_J, &r->elastic_change_J, &r->kinetic_change_J,
                 &r->energy_balance_residual_J, &r->period_s, &r->pull_in_stretch,
                 &r->pull_in_voltage_V, &r->pull_in_search_max_stretch, &r->long_term_voltage_V,
                 &r->long_term_stretch, &r->long_term_time_s, &r->error_bound_J,
                 &r->work_error_bound_J, &r->natural_period_s, &r->leakage_time_s};
  for (size_t i = 0; i < sizeof d / sizeof *d; i++) *d[i] = v++;
  for (int k = 0; k < DEAP_N_LIMITS; k++) {
    r->margin[k] = v++;
    r->limit_time_s[k] = v++;
    r->long_term_margin[k] = v++;
  }
  r->completed = 3;
  r->energy_valid = 4;
  r->first_limit = 2;
  r->binding_limit = 1;
  r->long_term_limit = 0;
  r->quasi_static = 5;
  r->full = 6;
  r->n_prony_kept = 7;
  r->integrator = "rk8pd";
  r->n_items = 2;
  strcpy(r->items[1].name, "leakage");
  r->steps = 1234;
  r->rhs_evals = 5678;
  r->n_samples = 91;
  strcpy(r->warnings, "a warning");
}

static void test_sim_quantities(void **state) {
  (void)state;
  deap_sim_result *r = deap_sim_result_alloc();
  assert_non_null(r);
  fill_sim(r);
  /* the oracle: every quantity by name, written out independently of the library's table */
  const struct {
    deap_sim_quantity q;
    const char *name;
    double field;
  } want[] = {
      {DEAP_SIM_STRETCH_MAX, "stretch_max", r->stretch_max},
      {DEAP_SIM_STRETCH_MIN, "stretch_min", r->stretch_min},
      {DEAP_SIM_CAPACITANCE_MAX_F, "capacitance_max_F", r->capacitance_max_F},
      {DEAP_SIM_CAPACITANCE_MIN_F, "capacitance_min_F", r->capacitance_min_F},
      {DEAP_SIM_CHARGE_MOVED_C, "charge_moved_C", r->charge_moved_C},
      {DEAP_SIM_VOLTAGE_MAX_V, "voltage_max_V", r->voltage_max_V},
      {DEAP_SIM_ENERGY_CONVERTED_J, "energy_converted_J", r->energy_converted_J},
      {DEAP_SIM_ACTUATION_ENERGY_J, "actuation_energy_J", r->actuation_energy_J},
      {DEAP_SIM_ACTUATION_J, "actuation_J", r->actuation_J},
      {DEAP_SIM_LEAKAGE_LOSS_J, "leakage_loss_J", r->leakage_loss_J},
      {DEAP_SIM_SERIES_LOSS_J, "series_loss_J", r->series_loss_J},
      {DEAP_SIM_LOSSES_J, "losses_J", r->losses_J},
      {DEAP_SIM_ENERGY_NET_J, "energy_net_J", r->energy_net_J},
      {DEAP_SIM_ENERGY_HARVESTED_J, "energy_harvested_J", r->energy_harvested_J},
      {DEAP_SIM_ENERGY_PAPER_CONVENTION_J, "energy_paper_convention_J",
       r->energy_paper_convention_J},
      {DEAP_SIM_MASS_FOR_DENSITY_KG, "mass_for_density_kg", r->mass_for_density_kg},
      {DEAP_SIM_ENERGY_DENSITY_J_PER_KG, "energy_density_J_per_kg", r->energy_density_J_per_kg},
      {DEAP_SIM_POWER_W, "power_W", r->power_W},
      {DEAP_SIM_WORK_IN_J, "work_in_J", r->work_in_J},
      {DEAP_SIM_DISSIPATED_J, "dissipated_J", r->dissipated_J},
      {DEAP_SIM_SNAP_LOSS_J, "snap_loss_J", r->snap_loss_J},
      {DEAP_SIM_ELASTIC_CHANGE_J, "elastic_change_J", r->elastic_change_J},
      {DEAP_SIM_KINETIC_CHANGE_J, "kinetic_change_J", r->kinetic_change_J},
      {DEAP_SIM_ENERGY_BALANCE_RESIDUAL_J, "energy_balance_residual_J",
       r->energy_balance_residual_J},
      {DEAP_SIM_PERIOD_S, "period_s", r->period_s},
      {DEAP_SIM_PULL_IN_STRETCH, "pull_in_stretch", r->pull_in_stretch},
      {DEAP_SIM_PULL_IN_VOLTAGE_V, "pull_in_voltage_V", r->pull_in_voltage_V},
      {DEAP_SIM_PULL_IN_SEARCH_MAX_STRETCH, "pull_in_search_max_stretch",
       r->pull_in_search_max_stretch},
      {DEAP_SIM_LONG_TERM_VOLTAGE_V, "long_term_voltage_V", r->long_term_voltage_V},
      {DEAP_SIM_LONG_TERM_STRETCH, "long_term_stretch", r->long_term_stretch},
      {DEAP_SIM_LONG_TERM_TIME_S, "long_term_time_s", r->long_term_time_s},
      {DEAP_SIM_ERROR_BOUND_J, "error_bound_J", r->error_bound_J},
      {DEAP_SIM_WORK_ERROR_BOUND_J, "work_error_bound_J", r->work_error_bound_J},
      {DEAP_SIM_NATURAL_PERIOD_S, "natural_period_s", r->natural_period_s},
      {DEAP_SIM_LEAKAGE_TIME_S, "leakage_time_s", r->leakage_time_s},
  };
  assert_int_equal(sizeof want / sizeof *want, DEAP_SIM_N_QUANTITIES);
  for (size_t i = 0; i < sizeof want / sizeof *want; i++) {
    assert_true(deap_sim_result_value(r, want[i].q) == want[i].field);
    assert_string_equal(deap_sim_quantity_name(want[i].q), want[i].name);
  }
  assert_true(isnan(deap_sim_result_value(r, DEAP_SIM_N_QUANTITIES)));
  assert_true(isnan(deap_sim_result_value(r, (deap_sim_quantity)-1)));
  assert_null(deap_sim_quantity_name(DEAP_SIM_N_QUANTITIES));
  deap_sim_result_free(r);
  deap_sim_result_free(NULL);
}

static void test_sim_getters(void **state) {
  (void)state;
  deap_sim_result *r = deap_sim_result_alloc();
  assert_non_null(r);
  fill_sim(r);
  for (int k = 0; k < DEAP_N_LIMITS; k++) {
    assert_true(deap_sim_result_margin(r, k) == r->margin[k]);
    assert_true(deap_sim_result_limit_time(r, k) == r->limit_time_s[k]);
    assert_true(deap_sim_result_long_term_margin(r, k) == r->long_term_margin[k]);
  }
  assert_true(isnan(deap_sim_result_margin(r, DEAP_N_LIMITS)));
  assert_true(isnan(deap_sim_result_limit_time(r, -1)));
  assert_true(isnan(deap_sim_result_long_term_margin(r, DEAP_N_LIMITS)));
  assert_int_equal(deap_sim_result_completed(r), 3);
  assert_int_equal(deap_sim_result_energy_valid(r), 4);
  assert_int_equal(deap_sim_result_first_limit(r), 2);
  assert_int_equal(deap_sim_result_binding_limit(r), 1);
  assert_int_equal(deap_sim_result_long_term_limit(r), 0);
  assert_int_equal(deap_sim_result_quasi_static(r), 5);
  assert_int_equal(deap_sim_result_full(r), 6);
  assert_int_equal(deap_sim_result_prony_kept(r), 7);
  assert_string_equal(deap_sim_result_integrator(r), "rk8pd");
  assert_string_equal(deap_sim_result_warnings(r), "a warning");
  assert_int_equal(deap_sim_result_n_items(r), 2);
  assert_ptr_equal(deap_sim_result_item(r, 1), &r->items[1]);
  assert_string_equal(deap_sim_result_item(r, 1)->name, "leakage");
  assert_null(deap_sim_result_item(r, 2));
  assert_int_equal(deap_sim_result_steps(r), 1234);
  assert_int_equal(deap_sim_result_rhs_evals(r), 5678);
  assert_int_equal(deap_sim_result_n_samples(r), 91);
  r->integrator = NULL; /* never run: reported as "none", as the JSON does */
  assert_string_equal(deap_sim_result_integrator(r), "none");
  deap_sim_result_free(r);
}

static void test_uq_getters(void **state) {
  (void)state;
  deap_uq_result *u = deap_uq_result_alloc();
  assert_non_null(u);
  u->method = DEAP_UQ_BLOCK_BOOTSTRAP;
  u->n_params = 9;
  u->n_samples = 11;
  u->n_failed = 2;
  for (int k = 0; k < DEAP_N_LIMITS; k++) u->limit_fraction[k] = 0.125 * (k + 1);
  u->centre_status = DEAP_EUNSTABLE;
  u->mc_quasi_static = 1;
  u->mc_reduction_shift = 0.03;
  u->out[DEAP_UQ_POWER].value = 42;
  assert_int_equal(deap_uq_result_method(u), DEAP_UQ_BLOCK_BOOTSTRAP);
  assert_int_equal(deap_uq_result_n_params(u), 9);
  assert_int_equal(deap_uq_result_n_samples(u), 11);
  assert_int_equal(deap_uq_result_n_failed(u), 2);
  for (int k = 0; k < DEAP_N_LIMITS; k++)
    assert_true(deap_uq_result_limit_fraction(u, k) == 0.125 * (k + 1));
  assert_true(isnan(deap_uq_result_limit_fraction(u, DEAP_N_LIMITS)));
  for (int i = 0; i < DEAP_UQ_N_OUTPUTS; i++)
    assert_ptr_equal(deap_uq_result_output(u, i), &u->out[i]);
  assert_true(deap_uq_result_output(u, DEAP_UQ_POWER)->value == 42);
  assert_null(deap_uq_result_output(u, DEAP_UQ_N_OUTPUTS));
  assert_null(deap_uq_result_output(u, -1));
  assert_ptr_equal(deap_uq_result_extrapolation(u), &u->extrapolation);
  assert_ptr_equal(deap_uq_result_centre(u), &u->centre);
  assert_int_equal(deap_uq_result_centre_status(u), DEAP_EUNSTABLE);
  assert_int_equal(deap_uq_result_mc_quasi_static(u), 1);
  assert_true(deap_uq_result_mc_reduction_shift(u) == 0.03);
  deap_uq_result_free(u);
  deap_uq_result_free(NULL);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_sim_quantities),
      cmocka_unit_test(test_sim_getters),
      cmocka_unit_test(test_uq_getters),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
