/* The JSON parameter file, schema deapfit.params/1 (jansson). */
#define _POSIX_C_SOURCE 200809L
#include "deapfit/params.h"
#include "deapfit/io.h"
#include "deapfit/version.h"
#include "internal.h"
#include "params_internal.h"
#include "record_internal.h"

#include <jansson.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

void deap_params_init(deap_params *p) {
  memset(p, 0, sizeof *p);
  p->material.C10 = p->material.C20 = p->material.C30 = NAN;
  for (int i = 0; i < DEAP_YEOH_N; i++) p->stderr_C[i] = NAN;
  p->stderr_g_inf = NAN;
  for (int k = 0; k < DEAP_MAX_PRONY; k++) p->stderr_g[k] = p->stderr_tau[k] = NAN;
  for (int i = 0; i < DEAP_MAX_FIT_PARAMS; i++) {
    p->value[i] = p->std_error[i] = p->ci95_low[i] = p->ci95_high[i] = NAN;
    p->identifiable[i] = 1;
  }
  p->condition_number = NAN;
  p->prediction_error.worst_pct = NAN;
  p->cost = p->rms_Pa = p->r2 = p->residual_variance = NAN;
  p->rows.search_C10 = p->rows.search_cost = NAN;
  for (int m = 0; m < DEAP_N_MODES; m++) {
    p->stability[m].range_min = p->stability[m].range_max = NAN;
    p->stability[m].first_unstable_stretch = NAN;
    p->stability_check[m] = p->stability[m];
  }
}

/* A finite number, or JSON null for NAN/Inf (JSON has no NaN). */
static json_t *num(double v) { return isfinite(v) ? json_real(v) : json_null(); }

/* fit.rows: which rows the term-count search and the final fit used (cap_per_file 0 = every
 * row; search absent when none ran). */
static json_t *rows_obj(const deap_fit_rows *r) {
  json_t *o = json_object();
  json_object_set_new(o, "available", json_integer((json_int_t)r->available));
  if (r->search_used) {
    json_t *s = json_object();
    json_object_set_new(s, "used", json_integer((json_int_t)r->search_used));
    json_object_set_new(s, "cap_per_file", json_integer((json_int_t)r->search_cap));
    if (isfinite(r->search_C10)) json_object_set_new(s, "C10_Pa", num(r->search_C10));
    if (isfinite(r->search_cost)) json_object_set_new(s, "cost", num(r->search_cost));
    json_object_set_new(o, "search", s);
  }
  json_t *f = json_object();
  json_object_set_new(f, "used", json_integer((json_int_t)r->final_used));
  json_object_set_new(f, "cap_per_file", json_integer((json_int_t)r->final_cap));
  json_object_set_new(o, "final", f);
  return o;
}

static int find_name(const deap_params *p, const char *name) {
  for (size_t i = 0; i < p->n_fit_params; i++)
    if (strcmp(p->names[i], name) == 0) return (int)i;
  return -1;
}

static json_t *value_obj(const deap_params *p, const char *name, double value, double std_error,
                         const char *unit) {
  json_t *o = json_object();
  json_object_set_new(o, "value", num(value));
  json_object_set_new(o, "stderr", num(std_error));
  json_object_set_new(o, "unit", json_string(unit));
  int i = find_name(p, name);
  if (i >= 0) {
    json_t *ci = json_array();
    json_array_append_new(ci, num(p->ci95_low[i]));
    json_array_append_new(ci, num(p->ci95_high[i]));
    json_object_set_new(o, "ci95", ci);
    json_object_set_new(o, "identifiable", json_boolean(p->identifiable[i]));
    if (p->at_bound[i]) json_object_set_new(o, "at_bound", json_true());
  } else {
    json_object_set_new(o, "fitted", json_false());
  }
  return o;
}

static json_t *matrix(const double *m, size_t n) {
  json_t *rows = json_array();
  for (size_t i = 0; i < n; i++) {
    json_t *row = json_array();
    for (size_t j = 0; j < n; j++) json_array_append_new(row, num(m[i * DEAP_MAX_FIT_PARAMS + j]));
    json_array_append_new(rows, row);
  }
  return rows;
}

static json_t *split_list(const char *text) {
  json_t *a = json_array();
  const char *s = text;
  while (s && *s) {
    const char *e = strstr(s, "; ");
    size_t len = e ? (size_t)(e - s) : strlen(s);
    if (len) json_array_append_new(a, json_stringn(s, len));
    s = e ? e + 2 : NULL;
  }
  return a;
}

static json_t *prediction_obj(const deap_prediction_error *e) {
  json_t *o = json_object(), *files = json_array();
  json_object_set_new(o, "method", json_string(e->method));
  for (size_t i = 0; i < e->n_files; i++) {
    json_t *f = json_object();
    json_object_set_new(f, "path", json_string(e->per_file[i].path));
    json_object_set_new(f, "rms_pct", num(e->per_file[i].rms_pct));
    json_object_set_new(f, "rms_Pa", num(e->per_file[i].rms_Pa));
    if (!e->per_file[i].converged) { /* only then: a converged refit writes what it always did */
      json_object_set_new(f, "converged", json_false());
      json_object_set_new(f, "termination", json_string(e->per_file[i].termination));
    }
    json_array_append_new(files, f);
  }
  json_object_set_new(o, "per_file", files);
  json_object_set_new(o, "worst_pct", num(e->worst_pct));
  return o; /* e->seconds stays out: the same fit writes the same file */
}

/* The model the values belong to (model.h). */
static json_t *model_obj(const deap_material *m) {
  json_t *o = json_object();
  json_object_set_new(o, "formulation", json_string(deap_formulation_name(m->formulation)));
  json_object_set_new(o, "slack", json_string(deap_slack_name(m->slack)));
  if (m->loss_factor > 0) json_object_set_new(o, "loss_factor", json_real(m->loss_factor));
  return o;
}

/* "model": {"formulation", "slack", optional "loss_factor"}; a file written before the key
 * existed reads as the default model (nominal, slack film, no loss factor). */
static int read_model(json_t *root, const char *label, deap_material *m, deap_error *err) {
  m->formulation = DEAP_FORM_QLV_NOMINAL;
  m->slack = DEAP_SLACK_FILM;
  json_t *model = json_object_get(root, "model");
  if (!model) return DEAP_OK;
  const char *f = json_string_value(json_object_get(model, "formulation"));
  const char *s = json_string_value(json_object_get(model, "slack"));
  if (!json_is_object(model) || (json_object_get(model, "formulation") && deap_formulation_parse(f, &m->formulation)))
    return deap__fail(err, DEAP_EPARSE, label, 0, 0, NULL,
                     "\"model.formulation\" must be \"nominal\" or \"cauchy\"");
  if (json_object_get(model, "slack") && deap_slack_parse(s, &m->slack))
    return deap__fail(err, DEAP_EPARSE, label, 0, 0, NULL,
                     "\"model.slack\" must be \"film\", \"cut\" or \"none\"");
  m->loss_factor = 0;
  json_t *lf = json_object_get(model, "loss_factor");
  if (lf) {
    const double v = json_is_number(lf) ? json_number_value(lf) : NAN;
    if (!(v > 0 && v < 10))
      return deap__fail(err, DEAP_EPARSE, label, 0, 0, "model.loss_factor",
                       "\"model.loss_factor\" must be a loss tangent in (0, 10) (tan delta above "
                       "the relaxation window, from a frequency test)");
    m->loss_factor = v;
  }
  return DEAP_OK;
}

static json_t *stability_obj(const deap_stability st[DEAP_N_MODES]) {
  json_t *o = json_object();
  for (int m = 0; m < DEAP_N_MODES; m++) {
    json_t *e = json_object();
    json_t *r = json_array();
    json_array_append_new(r, num(st[m].range_min));
    json_array_append_new(r, num(st[m].range_max));
    json_object_set_new(e, "stretch_range", r);
    json_object_set_new(e, "stable", json_boolean(!isfinite(st[m].first_unstable_stretch)));
    json_object_set_new(e, "first_unstable_stretch", num(st[m].first_unstable_stretch));
    json_object_set_new(o, deap_mode_get((deap_mode)m)->name, e);
  }
  return o;
}

char *deap_params_to_json(const deap_params *p) {
  json_t *root = json_object();
  json_object_set_new(root, "schema", json_string(DEAP_PARAMS_SCHEMA));
  json_t *units = json_object();
  json_object_set_new(units, "C10, C20, C30", json_string("Pa (instantaneous Yeoh constants)"));
  json_object_set_new(units, "g", json_string("- (normalised Prony weights)"));
  json_object_set_new(units, "tau", json_string("s"));
  json_object_set_new(units, "stress", json_string("Pa (nominal, 1st Piola-Kirchhoff)"));
  json_object_set_new(root, "units", units);

  json_t *yeoh = json_object();
  static const char *cn[DEAP_YEOH_N] = {"C10", "C20", "C30"};
  const double cv[DEAP_YEOH_N] = {p->material.C10, p->material.C20, p->material.C30};
  for (int i = 0; i < DEAP_YEOH_N; i++)
    json_object_set_new(yeoh, cn[i], value_obj(p, cn[i], cv[i], p->stderr_C[i], "Pa"));
  json_object_set_new(root, "yeoh", yeoh);

  if (p->material.n_prony > 0) {
    json_t *prony = json_object();
    json_t *ginf = json_object();
    json_object_set_new(ginf, "value", num(deap_material_g_inf(&p->material)));
    json_object_set_new(ginf, "stderr", num(p->stderr_g_inf));
    json_object_set_new(ginf, "unit", json_string("-"));
    json_object_set_new(prony, "g_inf", ginf);
    json_t *terms = json_array();
    for (int k = 0; k < p->material.n_prony; k++) {
      char gn[DEAP_NAME_LEN], tn[DEAP_NAME_LEN];
      snprintf(gn, sizeof gn, "g_%d", k + 1);
      snprintf(tn, sizeof tn, "tau_%d", k + 1);
      json_t *t = json_object();
      json_object_set_new(t, "g", value_obj(p, gn, p->material.g[k], p->stderr_g[k], "-"));
      json_object_set_new(t, "tau", value_obj(p, tn, p->material.tau[k], p->stderr_tau[k], "s"));
      json_array_append_new(terms, t);
    }
    json_object_set_new(prony, "terms", terms);
    json_object_set_new(root, "prony", prony);
  }

  json_object_set_new(root, "model", model_obj(&p->material));

  json_t *cov = json_object();
  json_t *names = json_array();
  for (size_t i = 0; i < p->n_fit_params; i++) json_array_append_new(names, json_string(p->names[i]));
  json_object_set_new(cov, "names", names);
  json_object_set_new(cov, "matrix", matrix(p->covariance, p->has_covariance ? p->n_fit_params : 0));
  json_object_set_new(cov, "correlation",
                      matrix(p->correlation, p->has_covariance ? p->n_fit_params : 0));
  json_object_set_new(cov, "condition_number", num(p->condition_number));
  json_object_set_new(cov, "unit", json_string("products of the parameters' units"));
  json_object_set_new(cov, "method", json_string("noise-only"));
  json_object_set_new(cov, "label", json_string("the fit's (J^T J)^-1 s^2: iid residuals assumed, "
                                                "too narrow when residuals are model error (see "
                                                "covariance_bootstrap)"));
  json_object_set_new(root, "covariance", cov);

  json_t *fit = json_object();
  json_object_set_new(fit, "backend", json_string(p->backend));
  json_object_set_new(fit, "iterations", json_integer(p->iterations));
  json_object_set_new(fit, "termination", json_string(p->termination));
  json_object_set_new(fit, "converged", json_boolean(p->converged));
  json_object_set_new(fit, "cost", num(p->cost));
  json_object_set_new(fit, "rms_Pa", num(p->rms_Pa));
  json_object_set_new(fit, "r2", num(p->r2));
  json_object_set_new(fit, "n_observations", json_integer((json_int_t)p->n_observations));
  json_object_set_new(fit, "dof", json_integer(p->dof));
  json_object_set_new(fit, "residual_variance", num(p->residual_variance));
  if (p->prony_selection[0]) json_object_set_new(fit, "prony_selection", json_string(p->prony_selection));
  if (p->rows.final_used) json_object_set_new(fit, "rows", rows_obj(&p->rows));
  json_object_set_new(fit, "warnings", split_list(p->warnings));
  if (p->prediction_error.method[0]) json_object_set_new(fit, "prediction_error", prediction_obj(&p->prediction_error));
  json_object_set_new(root, "fit", fit);

  json_t *stab = json_object();
  json_object_set_new(stab, "criterion", json_string("Drucker: d(Kirchhoff stress)/d(log stretch) > 0"));
  json_object_set_new(stab, "fitted_range", stability_obj(p->stability));
  if (p->stability_check[0].range_max > 0)
    json_object_set_new(stab, "check_range", stability_obj(p->stability_check));
  json_object_set_new(root, "stability", stab);

  json_t *inputs = json_array();
  for (size_t i = 0; i < p->n_inputs; i++) {
    const deap_input_stat *s = &p->inputs[i];
    json_t *o = json_object();
    json_object_set_new(o, "path", json_string(s->path));
    json_object_set_new(o, "sha256", json_string(s->sha256));
    json_object_set_new(o, "kind", json_string(s->kind == DEAP_TEST_RELAXATION ? "relaxation" : "tensile"));
    json_object_set_new(o, "mode", json_string(deap_mode_get(s->mode)->name));
    json_object_set_new(o, "rows", json_integer((json_int_t)s->rows));
    json_object_set_new(o, "rows_used", json_integer((json_int_t)s->rows_used));
    json_object_set_new(o, "weight_per_Pa", num(s->weight));
    json_object_set_new(o, "peak_stretch", num(s->peak_stretch));
    json_object_set_new(o, "peak_stress_Pa", num(s->peak_stress_Pa));
    json_object_set_new(o, "rms_Pa", num(s->rms_Pa));
    json_object_set_new(o, "r2", num(s->r2));
    if (isfinite(s->stress_instantaneous_Pa))
      json_object_set_new(o, "stress_instantaneous_Pa", num(s->stress_instantaneous_Pa));
    json_array_append_new(inputs, o);
  }
  json_object_set_new(root, "inputs", inputs);

  json_t *tool = json_object();
  json_object_set_new(tool, "name", json_string("deapfit"));
  json_object_set_new(tool, "version", json_string(deap_version()));
  json_object_set_new(root, "tool", tool);

  char *text = json_dumps(root, JSON_INDENT(2) | JSON_PRESERVE_ORDER | JSON_REAL_PRECISION(17));
  json_decref(root);
  if (!text) return NULL;
  /* json_dumps allocates with jansson's allocator (malloc by default); hand back a copy with a
   * trailing newline so the caller frees with free() whatever allocator jansson was built with. */
  size_t len = strlen(text);
  char *out = malloc(len + 2);
  if (out) {
    memcpy(out, text, len);
    out[len] = '\n';
    out[len + 1] = '\0';
  }
  free(text);
  return out;
}

int deap_params_write(const char *path, const deap_params *p, int overwrite, deap_error *err) {
  char *text = deap_params_to_json(p);
  if (!text) return DEAP_FAIL(err, DEAP_ENOMEM, "out of memory serialising parameters");
  int rc = deap_atomic_write_string(path, overwrite, text, err);
  free(text);
  return rc;
}

/* ---- reading ---- */

/* Caps checked before jansson builds a tree: a deapfit parameter file is well under 1 MiB and a few
 * thousand JSON values (a 40-parameter covariance is 3200 numbers), so anything far beyond is not
 * one and is refused before it costs memory (jansson spends ~40 bytes per value). */
#define PARAMS_MAX_BYTES ((size_t)16 << 20)
#define PARAMS_MAX_VALUES ((size_t)1 << 17)

/* Where a JSON value sits in the file, for messages ("yeoh.C10"). */
typedef struct where_ctx {
  const char *label;
  deap_error *err;
} where_ctx;

static int get_number(json_t *o, const char *key, double *out, int required, const where_ctx *w,
                      const char *where) {
  json_t *v = json_object_get(o, key);
  if (!v || json_is_null(v)) {
    if (!required) return DEAP_OK;
    return deap__fail(w->err, DEAP_EPARSE, w->label, 0, 0, NULL, "missing number at \"%s.%s\"", where, key);
  }
  if (!json_is_number(v))
    return deap__fail(w->err, DEAP_EPARSE, w->label, 0, 0, NULL, "\"%s.%s\" must be a number", where, key);
  *out = json_number_value(v);
  return DEAP_OK;
}

/* The role whose unit list names the units a dimension accepts, for messages. */
static deap_role dim_role(deap_dim dim) {
  return dim == DEAP_DIM_PRESSURE ? DEAP_ROLE_STRESS : dim == DEAP_DIM_TIME ? DEAP_ROLE_TIME : DEAP_ROLE_STRAIN;
}

static const char *dim_name(deap_dim dim) {
  return dim == DEAP_DIM_PRESSURE ? "a stress" : dim == DEAP_DIM_TIME ? "a time" : "dimensionless";
}

/* The optional "unit" of a value object, looked up in the readers' one unit table; a missing unit
 * is the SI unit the file format states ("units" block). Unknown units and units of another
 * dimension are refused, never ignored. */
static int get_unit(json_t *o, deap_dim dim, const deap_unit **unit, const where_ctx *w,
                    const char *path) {
  *unit = NULL;
  json_t *u = json_object_get(o, "unit");
  if (!u || json_is_null(u)) return DEAP_OK;
  if (!json_is_string(u))
    return deap__fail(w->err, DEAP_EUNITS, w->label, 0, 0, NULL, "\"%s.unit\" must be a string", path);
  const char *text = json_string_value(u);
  const deap_unit *found = deap__unit_find(text);
  if (!found || found->dim != dim)
    return deap__fail(w->err, DEAP_EUNITS, w->label, 0, 0, NULL,
                     "\"%s.unit\" is \"%.64s\", %s; expected %s unit (%s)", path, text,
                     found ? "a unit of another quantity" : "an unknown unit", dim_name(dim),
                     deap__role_units_hint(dim_role(dim)));
  *unit = found;
  return DEAP_OK;
}

/* {"value": v, "stderr": s, "unit": u} at parent.key; value and stderr converted to SI. */
static int get_value(json_t *parent, const char *key, deap_dim dim, double *value, double *std_error,
                     const where_ctx *w, const char *where) {
  json_t *o = json_object_get(parent, key);
  char path[128];
  snprintf(path, sizeof path, "%s.%s", where, key);
  if (!json_is_object(o))
    return deap__fail(w->err, DEAP_EPARSE, w->label, 0, 0, NULL, "missing object \"%s\" with \"value\"", path);
  const deap_unit *unit;
  int rc = get_unit(o, dim, &unit, w, path);
  if (!rc) rc = get_number(o, "value", value, 1, w, path);
  if (!rc) rc = get_number(o, "stderr", std_error, 0, w, path);
  if (!rc && unit) {
    *value = *value * unit->mul / unit->div;
    *std_error = *std_error * unit->mul / unit->div;
  }
  return rc;
}

/* g_inf is not a parameter of its own (g_inf = 1 - sum g_k); a file may state it, and a value
 * that disagrees beyond the rounding of a hand-written file means the terms are not what the
 * writer meant. */
#define G_INF_TOL 1e-6

static int parse_prony(json_t *prony, deap_params *p, const where_ctx *w) {
  json_t *terms = json_object_get(prony, "terms");
  if (!json_is_array(terms))
    return deap__fail(w->err, DEAP_EPARSE, w->label, 0, 0, NULL,
                     "\"prony.terms\" must be an array of at most %d terms", DEAP_MAX_PRONY);
  if (json_array_size(terms) > DEAP_MAX_PRONY)
    return deap__fail(w->err, DEAP_EPARSE, w->label, 0, 0, NULL,
                     "\"prony.terms\" has %zu terms; at most %d are allowed", json_array_size(terms),
                     DEAP_MAX_PRONY);
  deap_material *m = &p->material;
  m->n_prony = (int)json_array_size(terms);
  for (int k = 0; k < m->n_prony; k++) {
    char where[64];
    snprintf(where, sizeof where, "prony.terms[%d]", k);
    json_t *t = json_array_get(terms, (size_t)k);
    int rc = get_value(t, "g", DEAP_DIM_RATIO, &m->g[k], &p->stderr_g[k], w, where);
    if (!rc) rc = get_value(t, "tau", DEAP_DIM_TIME, &m->tau[k], &p->stderr_tau[k], w, where);
    if (rc) return rc;
    if (!(m->g[k] >= 0) || !(m->tau[k] > 0))
      return deap__fail(w->err, DEAP_EDATA, w->label, 0, 0, NULL,
                       "%s: g must be >= 0 and tau > 0 (got g = %g, tau = %g s)", where, m->g[k], m->tau[k]);
  }
  const double g_inf = deap_material_g_inf(m);
  if (g_inf < -1e-9)
    return deap__fail(w->err, DEAP_EDATA, w->label, 0, 0, NULL, "prony: sum of g_k = %.6g exceeds 1",
                     1 - g_inf);
  json_t *ginf = json_object_get(prony, "g_inf");
  if (!json_is_object(ginf)) return DEAP_OK;
  double stated = NAN;
  const deap_unit *unit;
  int rc = get_unit(ginf, DEAP_DIM_RATIO, &unit, w, "prony.g_inf");
  if (!rc) rc = get_number(ginf, "value", &stated, 0, w, "prony.g_inf");
  if (!rc) rc = get_number(ginf, "stderr", &p->stderr_g_inf, 0, w, "prony.g_inf");
  if (rc) return rc;
  if (unit) {
    stated = stated * unit->mul / unit->div;
    p->stderr_g_inf = p->stderr_g_inf * unit->mul / unit->div;
  }
  if (!isnan(stated) && !(fabs(stated - g_inf) <= G_INF_TOL))
    return deap__fail(w->err, DEAP_EDATA, w->label, 0, 0, NULL,
                     "\"prony.g_inf.value\" is %.10g but 1 - sum of the %d g_k is %.10g (they differ "
                     "by more than %g): g_inf follows from the terms; correct it or remove it",
                     stated, m->n_prony, g_inf, G_INF_TOL);
  return DEAP_OK;
}

/* "covariance": {"names": [...], "matrix": [[...], ...]}. A matrix that is empty, null or all
 * null means the set has none (deapfit writes [] for a fit without one); any other matrix must be
 * a covariance of the named parameters (deap__covariance_check), or the file is refused. */
static int parse_covariance(json_t *cov, deap_params *p, const where_ctx *w) {
  json_t *names = json_object_get(cov, "names"), *m = json_object_get(cov, "matrix");
  if (!json_is_array(names))
    return deap__fail(w->err, DEAP_EPARSE, w->label, 0, 0, NULL,
                      "\"covariance.names\" must be an array of parameter names");
  const size_t n = json_array_size(names);
  if (n > DEAP_MAX_FIT_PARAMS)
    return deap__fail(w->err, DEAP_EDATA, w->label, 0, 0, NULL,
                      "\"covariance.names\" has %zu names; at most %d parameters are fitted", n,
                      DEAP_MAX_FIT_PARAMS);
  const char *np[DEAP_MAX_FIT_PARAMS];
  for (size_t i = 0; i < n; i++) {
    const char *s = json_string_value(json_array_get(names, i));
    if (!s || strlen(s) >= DEAP_NAME_LEN)
      return deap__fail(w->err, DEAP_EPARSE, w->label, 0, 0, NULL,
                        "\"covariance.names[%zu]\" must be a parameter name (a string)", i);
    deap__strlcpy(p->names[i], s, DEAP_NAME_LEN);
    np[i] = p->names[i];
  }
  p->n_fit_params = n;
  if (!m || json_is_null(m) || (json_is_array(m) && json_array_size(m) == 0)) return DEAP_OK;
  if (!json_is_array(m) || json_array_size(m) != n)
    return deap__fail(w->err, DEAP_EDATA, w->label, 0, 0, NULL,
                      "\"covariance.matrix\" must be %zu x %zu (one row and column per name in "
                      "\"covariance.names\"), got %s", n, n,
                      json_is_array(m) ? "another number of rows" : "no array");
  size_t n_null = 0;
  for (size_t i = 0; i < n; i++) {
    json_t *row = json_array_get(m, i);
    if (!json_is_array(row) || json_array_size(row) != n)
      return deap__fail(w->err, DEAP_EDATA, w->label, 0, 0, NULL,
                        "\"covariance.matrix\" must be %zu x %zu (one row and column per name in "
                        "\"covariance.names\"): row %zu is not %zu numbers", n, n, i, n);
    for (size_t j = 0; j < n; j++) {
      json_t *v = json_array_get(row, j);
      if (!json_is_number(v) && !json_is_null(v))
        return deap__fail(w->err, DEAP_EPARSE, w->label, 0, 0, NULL,
                          "\"covariance.matrix[%zu][%zu]\" must be a number", i, j);
      n_null += json_is_null(v);
      p->covariance[i * DEAP_MAX_FIT_PARAMS + j] = json_is_number(v) ? json_number_value(v) : NAN;
    }
  }
  if (n_null == n * n) return DEAP_OK; /* a fit whose covariance was undefined */
  int rc = deap__covariance_check(w->label, "covariance.matrix", n, np, p->covariance,
                                  DEAP_MAX_FIT_PARAMS, p->material.n_prony, w->err);
  if (!rc) p->has_covariance = 1;
  return rc;
}

/* The flags the fit wrote beside each material constant ("identifiable": false, "at_bound":
 * true), onto the fitted parameter of the same name: a set read back keeps them. */
static void parse_flags(json_t *yeoh, json_t *prony, deap_params *p) {
  json_t *terms = json_is_object(prony) ? json_object_get(prony, "terms") : NULL;
  for (size_t i = 0; i < p->n_fit_params; i++) {
    const char *name = p->names[i];
    json_t *o = NULL;
    int k;
    if (name[0] == 'C') o = json_object_get(yeoh, name);
    else if (sscanf(name, "g_%d", &k) == 1 && k >= 1)
      o = json_object_get(json_array_get(terms, (size_t)k - 1), "g");
    else if (sscanf(name, "tau_%d", &k) == 1 && k >= 1)
      o = json_object_get(json_array_get(terms, (size_t)k - 1), "tau");
    if (!json_is_object(o)) continue;
    if (json_is_false(json_object_get(o, "identifiable"))) p->identifiable[i] = 0;
    if (json_is_true(json_object_get(o, "at_bound"))) p->at_bound[i] = 1;
  }
}

static void parse_fit_summary(json_t *fit, deap_params *p, const where_ctx *w) {
  const char *b = json_string_value(json_object_get(fit, "backend"));
  deap__strlcpy(p->backend, b, sizeof p->backend);
  const char *t = json_string_value(json_object_get(fit, "termination"));
  deap__strlcpy(p->termination, t, sizeof p->termination);
  p->iterations = (int)json_integer_value(json_object_get(fit, "iterations"));
  p->converged = json_is_true(json_object_get(fit, "converged"));
  /* informative numbers: a wrong type leaves NAN rather than refusing the material */
  deap_error ignored;
  where_ctx quiet = {w->label, &ignored};
  get_number(fit, "cost", &p->cost, 0, &quiet, "fit");
  get_number(fit, "rms_Pa", &p->rms_Pa, 0, &quiet, "fit");
  get_number(fit, "r2", &p->r2, 0, &quiet, "fit");
}

static int parse_root(json_t *root, deap_params *p, const where_ctx *w) {
  json_t *schema = json_object_get(root, "schema");
  if (!json_is_string(schema) || strcmp(json_string_value(schema), DEAP_PARAMS_SCHEMA) != 0)
    return deap__fail(w->err, DEAP_EPARSE, w->label, 0, 0, NULL, "\"schema\" must be \"%s\"", DEAP_PARAMS_SCHEMA);
  json_t *yeoh = json_object_get(root, "yeoh");
  if (!json_is_object(yeoh))
    return deap__fail(w->err, DEAP_EPARSE, w->label, 0, 0, NULL, "missing object \"yeoh\"");
  double *cv[DEAP_YEOH_N] = {&p->material.C10, &p->material.C20, &p->material.C30};
  static const char *cn[DEAP_YEOH_N] = {"C10", "C20", "C30"};
  int rc;
  for (int i = 0; i < DEAP_YEOH_N; i++)
    if ((rc = get_value(yeoh, cn[i], DEAP_DIM_PRESSURE, cv[i], &p->stderr_C[i], w, "yeoh"))) return rc;
  json_t *prony = json_object_get(root, "prony");
  if (prony && !json_is_null(prony) && (rc = parse_prony(prony, p, w))) return rc;
  if ((rc = read_model(root, w->label, &p->material, w->err))) return rc;
  json_t *cov = json_object_get(root, "covariance");
  if (cov && !json_is_null(cov) && !json_is_object(cov))
    return deap__fail(w->err, DEAP_EPARSE, w->label, 0, 0, NULL,
                      "\"covariance\" must be an object with \"names\" and \"matrix\"");
  if (json_is_object(cov) && (rc = parse_covariance(cov, p, w))) return rc;
  parse_flags(yeoh, prony, p);
  json_t *fit = json_object_get(root, "fit");
  if (json_is_object(fit)) parse_fit_summary(fit, p, w);
  if (!isfinite(p->material.C10))
    return deap__fail(w->err, DEAP_EDATA, w->label, 0, 0, NULL, "\"yeoh.C10.value\" must be a finite number");
  if (!(p->material.C10 > 0))
    return deap__fail(w->err, DEAP_EDATA, w->label, 0, 0, NULL,
                     "\"yeoh.C10.value\" is %g Pa: it must be > 0 (the small-strain shear modulus is "
                     "2 C10)", p->material.C10);
  return DEAP_OK;
}

/* Number of JSON values in text (an upper bound: every ',' '[' '{' outside strings starts one),
 * counting stops past limit. A single pass with no allocation. */
static size_t count_values(const char *text, size_t len, size_t limit) {
  size_t n = 1;
  int in_string = 0;
  for (size_t i = 0; i < len && n <= limit; i++) {
    const char c = text[i];
    if (in_string) {
      if (c == '\\') i++;
      else if (c == '"') in_string = 0;
    } else if (c == '"') {
      in_string = 1;
    } else if (c == ',' || c == '[' || c == '{') {
      n++;
    }
  }
  return n;
}

/* jansson says "duplicate object key near '"C10"'": the quoted key, for the message. */
static const char *duplicate_key_name(const char *text, char *out, size_t n) {
  const char *q = strchr(text, '"');
  deap__strlcpy(out, q ? q : text, n);
  size_t len = strlen(out);
  if (len > 0 && out[len - 1] == '\'') out[len - 1] = '\0';
  return out;
}

static int parse_buffer(const char *text, size_t len, const char *label, deap_params *p, deap_error *err) {
  deap_params_init(p);
  if (len > PARAMS_MAX_BYTES)
    return deap__fail(err, DEAP_EDATA, label, 0, 0, NULL,
                      "%zu bytes: larger than the %zu MiB a parameter file may have (a deapfit "
                      "parameter file is well under 1 MiB); is this the right file?", len,
                      PARAMS_MAX_BYTES >> 20);
  if (count_values(text, len, PARAMS_MAX_VALUES) > PARAMS_MAX_VALUES)
    return deap__fail(err, DEAP_EDATA, label, 0, 0, NULL,
                     "more than %zu JSON values (a parameter file has at most a few thousand, and "
                     "at most %d Prony terms); is this the right file?", PARAMS_MAX_VALUES, DEAP_MAX_PRONY);
  json_error_t je;
  json_t *root = json_loadb(text, len, JSON_REJECT_DUPLICATES, &je);
  if (!root) {
    char key[sizeof je.text];
    if (json_error_code(&je) == json_error_duplicate_key)
      return deap__fail(err, DEAP_EPARSE, label, je.line, je.column, NULL,
                       "duplicate key %s: a key may appear only once in an object (which value "
                       "was meant?)", duplicate_key_name(je.text, key, sizeof key));
    return deap__fail(err, DEAP_EPARSE, label, je.line, je.column, NULL, "invalid JSON: %s", je.text);
  }
  where_ctx w = {label, err};
  int rc = parse_root(root, p, &w);
  json_decref(root);
  return rc;
}

int deap_params_parse(const char *text, const char *label, deap_params *p, deap_error *err) {
  if (!text) {
    deap_params_init(p);
    return DEAP_FAIL(err, DEAP_EINVAL, "no parameter text");
  }
  return parse_buffer(text, strlen(text), label, p, err);
}

int deap_params_read(const char *path, deap_params *p, deap_error *err) {
  deap_params_init(p);
  char *buf;
  size_t len;
  int rc = deap__read_capped(path, PARAMS_MAX_BYTES, "parameter file", &buf, &len, err);
  if (!rc) rc = parse_buffer(buf, len, path, p, err);
  free(buf);
  return rc;
}
