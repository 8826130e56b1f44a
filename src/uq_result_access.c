/* The opaque uncertainty result of the public API: allocation and getters over
 * src/uq_result_internal.h. */
#include "uq_result_internal.h"

#include <math.h>
#include <stdlib.h>

deap_uq_result *deap_uq_result_alloc(void) { return calloc(1, sizeof(deap_uq_result)); }

void deap_uq_result_free(deap_uq_result *res) { free(res); }

deap_uq_method deap_uq_result_method(const deap_uq_result *res) { return res->method; }

size_t deap_uq_result_n_params(const deap_uq_result *res) { return res->n_params; }

int deap_uq_result_n_samples(const deap_uq_result *res) { return res->n_samples; }

int deap_uq_result_n_failed(const deap_uq_result *res) { return res->n_failed; }
int deap_uq_result_n_over_budget(const deap_uq_result *res) { return res->n_over_budget; }
int deap_uq_result_stopped_early(const deap_uq_result *res) { return res->stopped_early; }

double deap_uq_result_limit_fraction(const deap_uq_result *res, int limit) {
  return limit >= 0 && limit < DEAP_N_LIMITS ? res->limit_fraction[limit] : NAN;
}

const deap_uq_output *deap_uq_result_output(const deap_uq_result *res, int id) {
  return id >= 0 && id < DEAP_UQ_N_OUTPUTS ? &res->out[id] : NULL;
}

const deap_uq_extrapolation *deap_uq_result_extrapolation(const deap_uq_result *res) {
  return &res->extrapolation;
}

const deap_sim_result *deap_uq_result_centre(const deap_uq_result *res) { return &res->centre; }

int deap_uq_result_centre_status(const deap_uq_result *res) { return res->centre_status; }

int deap_uq_result_mc_quasi_static(const deap_uq_result *res) { return res->mc_quasi_static; }

double deap_uq_result_mc_reduction_shift(const deap_uq_result *res) {
  return res->mc_reduction_shift;
}
