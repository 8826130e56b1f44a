/* The opaque simulation result of the public API: allocation and getters over
 * src/sim_result_internal.h. */
#include "sim_result_internal.h"

#include <math.h>
#include <stddef.h>
#include <stdlib.h>

deap_sim_result *deap_sim_result_alloc(void) { return calloc(1, sizeof(deap_sim_result)); }

void deap_sim_result_free(deap_sim_result *r) { free(r); }

/* Name and field of each deap_sim_quantity, in enum order. */
static const struct {
  const char *name;
  size_t offset;
} quantities[DEAP_SIM_N_QUANTITIES] = {
#define Q(id, field) [id] = {#field, offsetof(deap_sim_result, field)}
    Q(DEAP_SIM_STRETCH_MAX, stretch_max),
    Q(DEAP_SIM_STRETCH_MIN, stretch_min),
    Q(DEAP_SIM_CAPACITANCE_MAX_F, capacitance_max_F),
    Q(DEAP_SIM_CAPACITANCE_MIN_F, capacitance_min_F),
    Q(DEAP_SIM_CHARGE_MOVED_C, charge_moved_C),
    Q(DEAP_SIM_VOLTAGE_MAX_V, voltage_max_V),
    Q(DEAP_SIM_ENERGY_CONVERTED_J, energy_converted_J),
    Q(DEAP_SIM_ACTUATION_ENERGY_J, actuation_energy_J),
    Q(DEAP_SIM_ACTUATION_J, actuation_J),
    Q(DEAP_SIM_LEAKAGE_LOSS_J, leakage_loss_J),
    Q(DEAP_SIM_SERIES_LOSS_J, series_loss_J),
    Q(DEAP_SIM_LOSSES_J, losses_J),
    Q(DEAP_SIM_ENERGY_NET_J, energy_net_J),
    Q(DEAP_SIM_ENERGY_HARVESTED_J, energy_harvested_J),
    Q(DEAP_SIM_ENERGY_PAPER_CONVENTION_J, energy_paper_convention_J),
    Q(DEAP_SIM_MASS_FOR_DENSITY_KG, mass_for_density_kg),
    Q(DEAP_SIM_ENERGY_DENSITY_J_PER_KG, energy_density_J_per_kg),
    Q(DEAP_SIM_POWER_W, power_W),
    Q(DEAP_SIM_WORK_IN_J, work_in_J),
    Q(DEAP_SIM_DISSIPATED_J, dissipated_J),
    Q(DEAP_SIM_SNAP_LOSS_J, snap_loss_J),
    Q(DEAP_SIM_ELASTIC_CHANGE_J, elastic_change_J),
    Q(DEAP_SIM_KINETIC_CHANGE_J, kinetic_change_J),
    Q(DEAP_SIM_ENERGY_BALANCE_RESIDUAL_J, energy_balance_residual_J),
    Q(DEAP_SIM_PERIOD_S, period_s),
    Q(DEAP_SIM_PULL_IN_STRETCH, pull_in_stretch),
    Q(DEAP_SIM_PULL_IN_VOLTAGE_V, pull_in_voltage_V),
    Q(DEAP_SIM_PULL_IN_SEARCH_MAX_STRETCH, pull_in_search_max_stretch),
    Q(DEAP_SIM_LONG_TERM_VOLTAGE_V, long_term_voltage_V),
    Q(DEAP_SIM_LONG_TERM_STRETCH, long_term_stretch),
    Q(DEAP_SIM_LONG_TERM_TIME_S, long_term_time_s),
    Q(DEAP_SIM_ERROR_BOUND_J, error_bound_J),
    Q(DEAP_SIM_WORK_ERROR_BOUND_J, work_error_bound_J),
    Q(DEAP_SIM_NATURAL_PERIOD_S, natural_period_s),
    Q(DEAP_SIM_LEAKAGE_TIME_S, leakage_time_s),
#undef Q
};

static int quantity_ok(deap_sim_quantity q) { return (int)q >= 0 && q < DEAP_SIM_N_QUANTITIES; }

static int limit_ok(int limit) { return limit >= 0 && limit < DEAP_N_LIMITS; }

const char *deap_sim_quantity_name(deap_sim_quantity q) {
  return quantity_ok(q) ? quantities[q].name : NULL;
}

double deap_sim_result_value(const deap_sim_result *r, deap_sim_quantity q) {
  if (!quantity_ok(q)) return NAN;
  return *(const double *)((const char *)r + quantities[q].offset);
}

int deap_sim_result_completed(const deap_sim_result *r) { return r->completed; }

int deap_sim_result_energy_valid(const deap_sim_result *r) { return r->energy_valid; }

double deap_sim_result_margin(const deap_sim_result *r, int limit) {
  return limit_ok(limit) ? r->margin[limit] : NAN;
}

double deap_sim_result_limit_time(const deap_sim_result *r, int limit) {
  return limit_ok(limit) ? r->limit_time_s[limit] : NAN;
}

double deap_sim_result_long_term_margin(const deap_sim_result *r, int limit) {
  return limit_ok(limit) ? r->long_term_margin[limit] : NAN;
}

int deap_sim_result_first_limit(const deap_sim_result *r) { return r->first_limit; }

int deap_sim_result_binding_limit(const deap_sim_result *r) { return r->binding_limit; }

int deap_sim_result_long_term_limit(const deap_sim_result *r) { return r->long_term_limit; }

int deap_sim_result_quasi_static(const deap_sim_result *r) { return r->quasi_static; }

int deap_sim_result_full(const deap_sim_result *r) { return r->full; }

int deap_sim_result_prony_kept(const deap_sim_result *r) { return r->n_prony_kept; }

const char *deap_sim_result_integrator(const deap_sim_result *r) {
  return r->integrator ? r->integrator : "none";
}

const char *deap_sim_result_warnings(const deap_sim_result *r) { return r->warnings; }

size_t deap_sim_result_n_items(const deap_sim_result *r) { return r->n_items; }

const deap_fidelity_item *deap_sim_result_item(const deap_sim_result *r, size_t i) {
  return i < r->n_items ? &r->items[i] : NULL;
}

long deap_sim_result_steps(const deap_sim_result *r) { return r->steps; }

long deap_sim_result_rhs_evals(const deap_sim_result *r) { return r->rhs_evals; }

size_t deap_sim_result_n_samples(const deap_sim_result *r) { return r->n_samples; }
