/* The propagation result as JSON (the "uncertainty" object of the main command and of
 * `deapfit simulate --json`), and a parameter distribution as JSON (its "parameters" object,
 * also the parameter file's "covariance_bootstrap", read back by deap_uq_dist_read). */
#include "deapfit/uncertainty.h"
#include "uq_result_internal.h"

#include <jansson.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>

static json_t *num(double v) { return isfinite(v) ? json_real(v) : json_null(); }

static json_t *pair(double a, double b) {
  json_t *x = json_array();
  json_array_append_new(x, num(a));
  json_array_append_new(x, num(b));
  return x;
}

static json_t *output_json(const deap_uq_output *o, int mc) {
  json_t *j = json_object();
  const int use_mc = mc && (isfinite(o->sd_mc) || o->too_few_samples);
  const double sd = use_mc ? o->sd_mc : o->sd_delta;
  json_object_set_new(j, "value", num(o->value));
  json_object_set_new(j, "stderr", num(sd));
  json_object_set_new(j, "ci95", use_mc ? pair(o->ci95_mc[0], o->ci95_mc[1])
                                        : pair(o->value - 1.959964 * sd, o->value + 1.959964 * sd));
  if (o->too_few_samples) json_object_set_new(j, "too_few_samples", json_true());
  json_object_set_new(j, "method", json_string(use_mc ? "monte-carlo" : "delta"));
  json_t *d = json_object();
  json_object_set_new(d, "stderr", num(o->sd_delta));
  json_object_set_new(d, "ci95", pair(o->value - 1.959964 * o->sd_delta, o->value + 1.959964 * o->sd_delta));
  json_object_set_new(j, "delta", d);
  if (mc) {
    json_t *m = json_object();
    json_object_set_new(m, "mean", num(o->mean_mc));
    json_object_set_new(m, "stderr", num(o->sd_mc));
    json_object_set_new(m, "ci95", pair(o->ci95_mc[0], o->ci95_mc[1]));
    json_object_set_new(m, "samples", json_integer((json_int_t)o->n_valid));
    if (o->too_few_samples) /* only then: a run where enough simulated writes what it always did */
      json_object_set_new(m, "note", json_string("no interval: fewer than the required share of "
                                                 "the samples simulated (min_sample_share)"));
    json_object_set_new(j, "monte_carlo", m);
  }
  json_object_set_new(j, "nonlinear", json_boolean(o->nonlinear));
  json_t *top = json_array();
  for (int t = 0; t < o->n_top; t++) {
    char name[16];
    json_t *e = json_object();
    json_object_set_new(e, "parameter", json_string(deap_uq_param_name((size_t)o->top_param[t], name, sizeof name)));
    json_object_set_new(e, "variance_share", json_real(o->top_share[t]));
    json_array_append_new(top, e);
  }
  json_object_set_new(j, "dominant", top);
  return j;
}

static json_t *dist_json(const deap_param_dist *d) {
  json_t *j = json_object();
  json_object_set_new(j, "method", json_string(deap_uq_method_name(d->method)));
  json_object_set_new(j, "label", json_string(d->method == DEAP_UQ_NOISE_ONLY
                                                  ? "noise-only (iid residuals assumed; too narrow "
                                                    "when residuals are model error)"
                                                  : "correlated residuals (files and blocks of "
                                                    "each history resampled)"));
  if (d->method == DEAP_UQ_BLOCK_BOOTSTRAP) {
    json_object_set_new(j, "replicates", json_integer(d->n_replicates));
    json_object_set_new(j, "blocks_per_file", json_integer(d->blocks_per_file));
  }
  json_object_set_new(j, "note", json_string(d->note));
  json_t *names = json_array(), *sd = json_object();
  for (size_t i = 0; i < d->n; i++) {
    char name[16];
    deap_uq_param_name(i, name, sizeof name);
    json_array_append_new(names, json_string(name));
    json_object_set_new(sd, name, num(sqrt(d->covariance[i * DEAP_UQ_MAX_P + i])));
  }
  json_object_set_new(j, "names", names);
  json_object_set_new(j, "stderr", sd);
  json_t *m = json_array();
  for (size_t i = 0; i < d->n; i++) {
    json_t *row = json_array();
    for (size_t k = 0; k < d->n; k++) json_array_append_new(row, num(d->covariance[i * DEAP_UQ_MAX_P + k]));
    json_array_append_new(m, row);
  }
  json_object_set_new(j, "covariance", m);
  json_object_set_new(j, "tau_window_s", pair(d->tau_window_s[0], d->tau_window_s[1]));
  return j;
}

char *deap_uq_dist_to_json(const deap_param_dist *d) {
  json_t *j = dist_json(d);
  if (!j) return NULL;
  json_object_set_new(j, "unit", json_string("products of the parameters' units (Pa, -, s)"));
  char *text = json_dumps(j, JSON_INDENT(2) | JSON_PRESERVE_ORDER | JSON_REAL_PRECISION(17));
  json_decref(j);
  return text;
}

char *deap_uq_result_to_json(const deap_param_dist *dist, const deap_uq_result *r) {
  json_t *root = json_object();
  if (!root) return NULL;
  json_object_set_new(root, "schema", json_string("deapfit.uncertainty/1"));
  json_object_set_new(root, "parameters", dist_json(dist));
  json_object_set_new(root, "monte_carlo_samples", json_integer(r->n_samples));
  json_object_set_new(root, "failed_samples", json_integer(r->n_failed));
  if (r->n_over_budget > 0) json_object_set_new(root, "over_budget_samples", json_integer(r->n_over_budget));
  if (r->stopped_early) json_object_set_new(root, "stopped_early", json_true());
  if (r->n_samples > 0 && r->n_failed > 0) {
    json_object_set_new(root, "min_sample_share", json_real(DEAP_UQ_MIN_SAMPLE_SHARE));
    json_object_set_new(root, "sample_max_steps", json_integer((json_int_t)r->sample_max_steps));
  }
  json_object_set_new(root, "monte_carlo_quasi_static", json_boolean(r->mc_quasi_static));
  json_object_set_new(root, "monte_carlo_reduction_shift_sd", num(r->mc_reduction_shift));
  json_t *outs = json_object();
  for (int k = 0; k < DEAP_UQ_N_OUTPUTS; k++)
    if (isfinite(r->out[k].value))
      json_object_set_new(outs, deap_uq_output_name(k), output_json(&r->out[k], r->n_samples > 0));
  json_object_set_new(root, "outputs", outs);
  json_t *lf = json_object();
  for (int l = 0; l < DEAP_N_LIMITS; l++)
    json_object_set_new(lf, deap_limit_name(l), r->n_samples > 0 ? num(r->limit_fraction[l]) : json_null());
  json_object_set_new(root, "limit_crossing_fraction", lf);
  const deap_uq_extrapolation *x = &r->extrapolation;
  json_t *e = json_object();
  json_object_set_new(e, "extrapolated", json_boolean(x->extrapolated));
  json_object_set_new(e, "scene_mode", json_string("equibiaxial"));
  json_object_set_new(e, "scene_stretch_max", num(x->scene_stretch_max));
  json_object_set_new(e, "scene_I1_max", num(x->scene_I1_max));
  json_object_set_new(e, "scene_mode_tested", json_boolean(x->scene_mode_tested));
  json_object_set_new(e, "fitted_stretch_max", num(x->fitted_stretch_max));
  json_object_set_new(e, "fitted_I1_max", num(x->fitted_I1_max));
  json_t *fm = json_object();
  for (int m = 0; m < DEAP_N_MODES; m++)
    if (isfinite(dist->fitted_stretch_max[m]))
      json_object_set_new(fm, deap_mode_get((deap_mode)m)->name, json_real(dist->fitted_stretch_max[m]));
  json_object_set_new(e, "fitted_stretch_max_by_mode", fm);
  json_object_set_new(e, "intervals_widened", json_false());
  json_object_set_new(e, "note", json_string(x->note));
  json_object_set_new(root, "extrapolation", e);
  char *text = json_dumps(root, JSON_INDENT(2) | JSON_REAL_PRECISION(10));
  json_decref(root);
  return text;
}
