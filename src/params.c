/* The JSON parameter file, schema deapfit.params/1 (jansson). */
#include "deapfit/params.h"
#include "deapfit/io.h"
#include "internal.h"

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
  for (int m = 0; m < DEAP_N_MODES; m++) {
    p->stability[m].range_min = p->stability[m].range_max = NAN;
    p->stability[m].first_unstable_stretch = NAN;
    p->stability_check[m] = p->stability[m];
  }
}

/* A finite number, or JSON null for NAN/Inf (JSON has no NaN). */
static json_t *num(double v) { return isfinite(v) ? json_real(v) : json_null(); }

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
  return o;
}

/* "model": {"formulation", "slack"}; a file written before the key existed reads as the default
 * model (nominal, slack film). */
static int read_model(json_t *root, const char *label, deap_material *m, deap_error *err) {
  m->formulation = DEAP_FORM_QLV_NOMINAL;
  m->slack = DEAP_SLACK_FILM;
  json_t *model = json_object_get(root, "model");
  if (!model) return DEAP_OK;
  const char *f = json_string_value(json_object_get(model, "formulation"));
  const char *s = json_string_value(json_object_get(model, "slack"));
  if (!json_is_object(model) || (json_object_get(model, "formulation") && deap_formulation_parse(f, &m->formulation)))
    return deap_fail(err, DEAP_EPARSE, label, 0, 0, NULL,
                     "\"model.formulation\" must be \"nominal\" or \"cauchy\"");
  if (json_object_get(model, "slack") && deap_slack_parse(s, &m->slack))
    return deap_fail(err, DEAP_EPARSE, label, 0, 0, NULL,
                     "\"model.slack\" must be \"film\", \"cut\" or \"none\"");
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
  json_object_set_new(tool, "version", json_string(DEAP_VERSION));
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

static int get_number(json_t *o, const char *key, double *out, int required, const char *label,
                      const char *where, deap_error *err) {
  json_t *v = json_object_get(o, key);
  if (!v || json_is_null(v)) {
    if (!required) return DEAP_OK;
    return deap_fail(err, DEAP_EPARSE, label, 0, 0, NULL, "missing number at \"%s.%s\"", where, key);
  }
  if (!json_is_number(v))
    return deap_fail(err, DEAP_EPARSE, label, 0, 0, NULL, "\"%s.%s\" must be a number", where, key);
  *out = json_number_value(v);
  return DEAP_OK;
}

static int get_value(json_t *parent, const char *key, double *value, double *std_error,
                     const char *label, const char *where, deap_error *err) {
  json_t *o = json_object_get(parent, key);
  char path[128];
  snprintf(path, sizeof path, "%s.%s", where, key);
  if (!json_is_object(o))
    return deap_fail(err, DEAP_EPARSE, label, 0, 0, NULL, "missing object \"%s\" with \"value\"", path);
  int rc = get_number(o, "value", value, 1, label, path, err);
  if (rc) return rc;
  return get_number(o, "stderr", std_error, 0, label, path, err);
}

int deap_params_parse(const char *text, const char *label, deap_params *p, deap_error *err) {
  deap_params_init(p);
  json_error_t je;
  json_t *root = json_loads(text, 0, &je);
  if (!root)
    return deap_fail(err, DEAP_EPARSE, label, je.line, je.column, NULL, "invalid JSON: %s", je.text);
  int rc = DEAP_OK;
  json_t *schema = json_object_get(root, "schema");
  if (!json_is_string(schema) || strcmp(json_string_value(schema), DEAP_PARAMS_SCHEMA) != 0) {
    rc = deap_fail(err, DEAP_EPARSE, label, 0, 0, NULL, "\"schema\" must be \"%s\"", DEAP_PARAMS_SCHEMA);
    goto done;
  }
  json_t *yeoh = json_object_get(root, "yeoh");
  if (!json_is_object(yeoh)) {
    rc = deap_fail(err, DEAP_EPARSE, label, 0, 0, NULL, "missing object \"yeoh\"");
    goto done;
  }
  double *cv[DEAP_YEOH_N] = {&p->material.C10, &p->material.C20, &p->material.C30};
  static const char *cn[DEAP_YEOH_N] = {"C10", "C20", "C30"};
  for (int i = 0; i < DEAP_YEOH_N; i++)
    if ((rc = get_value(yeoh, cn[i], cv[i], &p->stderr_C[i], label, "yeoh", err))) goto done;
  json_t *prony = json_object_get(root, "prony");
  if (prony && !json_is_null(prony)) {
    json_t *terms = json_object_get(prony, "terms");
    if (!json_is_array(terms) || json_array_size(terms) > DEAP_MAX_PRONY) {
      rc = deap_fail(err, DEAP_EPARSE, label, 0, 0, NULL,
                     "\"prony.terms\" must be an array of at most %d terms", DEAP_MAX_PRONY);
      goto done;
    }
    p->material.n_prony = (int)json_array_size(terms);
    double gsum = 0;
    for (int k = 0; k < p->material.n_prony; k++) {
      char where[64];
      snprintf(where, sizeof where, "prony.terms[%d]", k);
      json_t *t = json_array_get(terms, (size_t)k);
      if ((rc = get_value(t, "g", &p->material.g[k], &p->stderr_g[k], label, where, err))) goto done;
      if ((rc = get_value(t, "tau", &p->material.tau[k], &p->stderr_tau[k], label, where, err))) goto done;
      if (!(p->material.g[k] >= 0) || !(p->material.tau[k] > 0)) {
        rc = deap_fail(err, DEAP_EDATA, label, 0, 0, NULL,
                       "%s: g must be >= 0 and tau > 0 (got g = %g, tau = %g s)", where,
                       p->material.g[k], p->material.tau[k]);
        goto done;
      }
      gsum += p->material.g[k];
    }
    if (gsum > 1 + 1e-9) {
      rc = deap_fail(err, DEAP_EDATA, label, 0, 0, NULL, "prony: sum of g_k = %.6g exceeds 1", gsum);
      goto done;
    }
    json_t *ginf = json_object_get(prony, "g_inf");
    if (json_is_object(ginf)) get_number(ginf, "stderr", &p->stderr_g_inf, 0, label, "prony.g_inf", err);
  }
  if ((rc = read_model(root, label, &p->material, err))) goto done;
  json_t *cov = json_object_get(root, "covariance");
  if (json_is_object(cov)) {
    json_t *names = json_object_get(cov, "names"), *m = json_object_get(cov, "matrix");
    size_t n = json_is_array(names) ? json_array_size(names) : 0;
    if (n > DEAP_MAX_FIT_PARAMS) n = 0;
    p->n_fit_params = n;
    for (size_t i = 0; i < n; i++) {
      const char *s = json_string_value(json_array_get(names, i));
      deap_strlcpy(p->names[i], s ? s : "", DEAP_NAME_LEN);
    }
    if (json_is_array(m) && json_array_size(m) == n && n > 0) {
      p->has_covariance = 1;
      for (size_t i = 0; i < n; i++) {
        json_t *row = json_array_get(m, i);
        if (!json_is_array(row) || json_array_size(row) != n) {
          rc = deap_fail(err, DEAP_EPARSE, label, 0, 0, NULL,
                         "\"covariance.matrix\" must be %zu x %zu", n, n);
          goto done;
        }
        for (size_t j = 0; j < n; j++) {
          json_t *v = json_array_get(row, j);
          p->covariance[i * DEAP_MAX_FIT_PARAMS + j] = json_is_number(v) ? json_number_value(v) : NAN;
        }
      }
    }
  }
  json_t *fit = json_object_get(root, "fit");
  if (json_is_object(fit)) {
    const char *b = json_string_value(json_object_get(fit, "backend"));
    deap_strlcpy(p->backend, b, sizeof p->backend);
    const char *t = json_string_value(json_object_get(fit, "termination"));
    deap_strlcpy(p->termination, t, sizeof p->termination);
    p->iterations = (int)json_integer_value(json_object_get(fit, "iterations"));
    p->converged = json_is_true(json_object_get(fit, "converged"));
    get_number(fit, "cost", &p->cost, 0, label, "fit", err);
    get_number(fit, "rms_Pa", &p->rms_Pa, 0, label, "fit", err);
    get_number(fit, "r2", &p->r2, 0, label, "fit", err);
  }
  if (!isfinite(p->material.C10)) {
    rc = deap_fail(err, DEAP_EDATA, label, 0, 0, NULL, "\"yeoh.C10.value\" must be a finite number");
  } else if (!(p->material.C10 > 0)) {
    rc = deap_fail(err, DEAP_EDATA, label, 0, 0, NULL,
                   "\"yeoh.C10.value\" is %g Pa: it must be > 0 (the small-strain shear modulus is "
                   "2 C10)", p->material.C10);
  }
done:
  json_decref(root);
  return rc;
}

int deap_params_read(const char *path, deap_params *p, deap_error *err) {
  FILE *f = fopen(path, "rb");
  if (!f) return deap_fail(err, DEAP_EIO, path, 0, 0, NULL, "cannot open parameter file");
  size_t cap = 1 << 16, len = 0;
  char *buf = malloc(cap);
  size_t got;
  while (buf && (got = fread(buf + len, 1, cap - len - 1, f)) > 0) {
    len += got;
    if (len + 1 >= cap) {
      char *nb = realloc(buf, cap * 2);
      if (!nb) { free(buf); buf = NULL; break; }
      buf = nb;
      cap *= 2;
    }
  }
  fclose(f);
  if (!buf) return DEAP_FAIL(err, DEAP_ENOMEM, "out of memory reading %s", path);
  buf[len] = '\0';
  int rc = deap_params_parse(buf, path, p, err);
  free(buf);
  return rc;
}
