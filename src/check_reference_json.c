/* deapfit.reference/1: writing and reading a reference (check_reference.c). */
#include "deapfit/check.h"
#include "deapfit/params.h"
#include "internal.h"

#include <jansson.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

static const char *const MEASURE_KEY[DEAP_REF_N_MEASURES] = {"loading", "ratio"};
static const char *const MEASURE_TEXT[DEAP_REF_N_MEASURES] = {
    "every file: median over the constant-rate loading rows (a tensile test's loading branch, a "
    "relaxation test's ramp; stretch in coverage.loading_stretch_window) of ln(measured / "
    "predicted nominal stress)",
    "relaxation files: mean over the hold times of ln(R measured / R predicted), R = P(hold start "
    "+ T) / P(hold start)"};

static json_t *num(double v) { return isfinite(v) ? json_real(v) : json_null(); }

static double get_num(const json_t *o, const char *key) {
  const json_t *v = json_object_get(o, key);
  return json_is_number(v) ? json_number_value(v) : NAN;
}

static json_t *specimen_json(const deap_ref_specimen *s) {
  json_t *o = json_object(), *m = json_object();
  json_object_set_new(o, "file", json_string(s->label));
  json_object_set_new(o, "content_sha256", json_string(s->content_sha256));
  json_object_set_new(o, "kind", json_string(s->kind == DEAP_TEST_RELAXATION ? "relaxation" : "tensile"));
  json_object_set_new(o, "mode", json_string(deap_mode_get(s->mode)->name));
  json_object_set_new(o, "rate_per_s", num(s->rate_per_s));
  json_object_set_new(o, "stretch_peak", num(s->stretch_peak));
  json_object_set_new(o, "stretch_hi", num(s->stretch_hi));
  json_object_set_new(o, "hold_s", num(s->hold_s));
  for (int k = 0; k < DEAP_REF_N_MEASURES; k++) json_object_set_new(m, MEASURE_KEY[k], num(s->measure[k]));
  json_object_set_new(o, "measures", m);
  if (s->note[0]) json_object_set_new(o, "note", json_string(s->note));
  return o;
}

static json_t *scatter_json(const deap_ref_scatter *sc, int k) {
  json_t *o = json_object(), *ga = json_array();
  json_object_set_new(o, "definition", json_string(MEASURE_TEXT[k]));
  json_object_set_new(o, "n_specimens", json_integer((json_int_t)sc->n));
  json_object_set_new(o, "sd", num(sc->n ? sc->sd : NAN));
  json_object_set_new(o, "dof", json_real(sc->dof));
  json_object_set_new(o, "assumed", json_boolean(sc->assumed));
  json_object_set_new(o, "how", json_string(sc->how));
  for (size_t g = 0; g < sc->n_groups; g++) {
    const deap_ref_group *gr = &sc->group[g];
    json_t *j = json_object();
    json_object_set_new(j, "rate_per_s", num(gr->rate_per_s));
    json_object_set_new(j, "stretch_range", json_pack("[o,o]", num(gr->stretch_lo), num(gr->stretch_hi)));
    json_object_set_new(j, "n", json_integer((json_int_t)gr->n));
    json_object_set_new(j, "mean", num(gr->mean));
    json_object_set_new(j, "sd", num(gr->sd));
    json_array_append_new(ga, j);
  }
  json_object_set_new(o, "groups", ga);
  return o;
}

char *deap_reference_to_json(const deap_reference *ref, const char *model_json, const char *command_json) {
  json_t *model = model_json ? json_loads(model_json, 0, NULL) : NULL;
  if (!model) return NULL;
  const deap_reference_options *o = &ref->options;
  json_t *root = json_object(), *sp = json_array(), *sc = json_object(), *cov = json_object(),
         *modes = json_array(), *opt = json_object();
  json_object_set_new(root, "schema", json_string("deapfit.reference/1"));
  json_object_set_new(root, "units", json_pack("{s:s,s:s,s:s}", "measures, sd", "natural log of a "
                      "stress ratio (0.01 = about 1 %)", "rate", "1/s", "time", "s"));
  for (int m = 0; m < DEAP_N_MODES; m++)
    if (ref->modes_tested[m]) json_array_append_new(modes, json_string(deap_mode_get((deap_mode)m)->name));
  json_object_set_new(cov, "modes", modes);
  json_object_set_new(cov, "loading_rate_per_s", json_pack("[o,o]", num(ref->loading_rate_min), num(ref->loading_rate_max)));
  json_object_set_new(cov, "tensile_rate_per_s", json_pack("[o,o]", num(ref->tensile_rate_min), num(ref->tensile_rate_max)));
  json_object_set_new(cov, "tensile_stretch_max", num(ref->tensile_stretch_max));
  json_object_set_new(cov, "loading_stretch_window", json_pack("[f,o]", o->stretch_min, num(ref->loading_stretch_hi)));
  json_object_set_new(cov, "ramp_rate_per_s", json_pack("[o,o]", num(ref->ramp_rate_min), num(ref->ramp_rate_max)));
  json_object_set_new(cov, "hold_stretch", json_pack("[o,o]", num(ref->relax_stretch_min), num(ref->relax_stretch_max)));
  json_object_set_new(cov, "hold_time_max_s", num(ref->relax_hold_min_s));
  json_object_set_new(root, "coverage", cov);
  json_object_set_new(opt, "stretch_min", json_real(o->stretch_min));
  json_object_set_new(opt, "rate_tol", json_real(o->rate_tol));
  json_object_set_new(opt, "level_tol", json_real(o->level_tol));
  json_object_set_new(opt, "hold_times_s", json_pack("[f,f,f]", o->hold_times_s[0], o->hold_times_s[1], o->hold_times_s[2]));
  json_object_set_new(opt, "assumed_sd", json_real(o->assumed_sd));
  json_object_set_new(opt, "min_specimens", json_integer((json_int_t)o->min_specimens));
  json_object_set_new(opt, "z_warn", json_real(o->z_warn));
  json_object_set_new(opt, "z_fail", json_real(o->z_fail));
  json_object_set_new(root, "options", opt);
  for (int k = 0; k < DEAP_REF_N_MEASURES; k++) json_object_set_new(sc, MEASURE_KEY[k], scatter_json(&ref->scatter[k], k));
  json_object_set_new(root, "scatter", sc);
  for (size_t i = 0; i < ref->n_specimens; i++) json_array_append_new(sp, specimen_json(&ref->specimen[i]));
  json_object_set_new(root, "specimens", sp);
  json_t *cmd = command_json ? json_loads(command_json, 0, NULL) : NULL;
  if (cmd) json_object_set_new(root, "command", cmd);
  json_object_set_new(root, "model", model);
  char *text = json_dumps(root, JSON_INDENT(2) | JSON_REAL_PRECISION(17));
  json_decref(root);
  return text;
}

static void pair(const json_t *o, const char *key, double *a, double *b) {
  const json_t *v = json_object_get(o, key);
  const json_t *x = json_array_get(v, 0), *y = json_array_get(v, 1);
  *a = json_is_number(x) ? json_number_value(x) : NAN;
  *b = json_is_number(y) ? json_number_value(y) : NAN;
}

static void read_specimen(const json_t *o, deap_ref_specimen *s) {
  memset(s, 0, sizeof *s);
  const char *f = json_string_value(json_object_get(o, "file"));
  const char *h = json_string_value(json_object_get(o, "content_sha256"));
  const char *k = json_string_value(json_object_get(o, "kind"));
  const char *m = json_string_value(json_object_get(o, "mode"));
  deap__strlcpy(s->label, f ? f : "", sizeof s->label);
  deap__strlcpy(s->content_sha256, h ? h : "", sizeof s->content_sha256);
  s->kind = k && !strcmp(k, "relaxation") ? DEAP_TEST_RELAXATION : DEAP_TEST_TENSILE;
  if (!m || deap_mode_parse(m, &s->mode)) s->mode = DEAP_MODE_UNIAXIAL;
  s->rate_per_s = get_num(o, "rate_per_s");
  s->stretch_peak = get_num(o, "stretch_peak");
  s->stretch_hi = get_num(o, "stretch_hi");
  s->hold_s = get_num(o, "hold_s");
  for (int j = 0; j < DEAP_REF_N_MEASURES; j++) s->measure[j] = get_num(json_object_get(o, "measures"), MEASURE_KEY[j]);
}

static void read_scatter(const json_t *o, deap_ref_scatter *sc) {
  memset(sc, 0, sizeof *sc);
  sc->n = (size_t)json_integer_value(json_object_get(o, "n_specimens"));
  sc->sd = get_num(o, "sd");
  sc->dof = get_num(o, "dof");
  sc->assumed = json_is_true(json_object_get(o, "assumed"));
  const char *how = json_string_value(json_object_get(o, "how"));
  deap__strlcpy(sc->how, how ? how : "", sizeof sc->how);
  const json_t *ga = json_object_get(o, "groups");
  for (size_t g = 0; g < json_array_size(ga) && g < DEAP_REF_MAX_GROUPS; g++) {
    const json_t *j = json_array_get(ga, g);
    deap_ref_group *gr = &sc->group[sc->n_groups++];
    gr->rate_per_s = get_num(j, "rate_per_s");
    pair(j, "stretch_range", &gr->stretch_lo, &gr->stretch_hi);
    gr->n = (size_t)json_integer_value(json_object_get(j, "n"));
    gr->mean = get_num(j, "mean");
    gr->sd = get_num(j, "sd");
  }
}

int deap_reference_read(const char *path, deap_reference *ref, deap_error *err) {
  memset(ref, 0, sizeof *ref);
  json_error_t je;
  json_t *root = json_load_file(path, JSON_REJECT_DUPLICATES, &je);
  if (!root) {
    const int io = je.line < 0 || strstr(je.text, "open");
    return deap__fail(err, io ? DEAP_EIO : DEAP_EPARSE, path, je.line, je.column, NULL, "%s", je.text);
  }
  int rc = 0;
  const char *schema = json_string_value(json_object_get(root, "schema"));
  const json_t *model = json_object_get(root, "model"), *sc = json_object_get(root, "scatter"),
               *cov = json_object_get(root, "coverage"), *opt = json_object_get(root, "options"),
               *sp = json_object_get(root, "specimens");
  if (!schema || strcmp(schema, "deapfit.reference/1"))
    rc = deap__fail(err, DEAP_EPARSE, path, 0, 0, "schema", "not a deapfit.reference/1 file "
                    "(make one with deapfit reference)");
  else if (!json_is_object(model) || !json_is_object(sc) || !json_is_object(cov) ||
           !json_is_object(opt) || !json_is_array(sp) || json_array_size(sp) > DEAP_REF_MAX_SPECIMENS)
    rc = deap__fail(err, DEAP_EPARSE, path, 0, 0, NULL, "a reference needs \"model\", \"scatter\", "
                    "\"coverage\", \"options\" and \"specimens\" (at most %d)", DEAP_REF_MAX_SPECIMENS);
  if (!rc) {
    char *mt = json_dumps(model, 0);
    deap_params *p = deap_params_alloc();
    rc = !mt || !p ? DEAP_FAIL(err, DEAP_ENOMEM, "out of memory") : deap_params_parse(mt, path, p, err);
    if (!rc) ref->material = *deap_params_material(p);
    deap_params_free(p);
    free(mt);
  }
  if (!rc) {
    deap_reference_options *o = &ref->options;
    *o = deap_reference_default_options();
    o->stretch_min = get_num(opt, "stretch_min");
    o->rate_tol = get_num(opt, "rate_tol");
    o->level_tol = get_num(opt, "level_tol");
    for (int j = 0; j < DEAP_REF_N_TIMES; j++) {
      const json_t *t = json_array_get(json_object_get(opt, "hold_times_s"), (size_t)j);
      o->hold_times_s[j] = json_is_number(t) ? json_number_value(t) : NAN;
    }
    o->assumed_sd = get_num(opt, "assumed_sd");
    o->min_specimens = (size_t)json_integer_value(json_object_get(opt, "min_specimens"));
    o->z_warn = get_num(opt, "z_warn");
    o->z_fail = get_num(opt, "z_fail");
    if (!(o->stretch_min >= 1 && o->rate_tol >= 0 && o->level_tol >= 0 && o->z_warn > 0 && o->z_fail >= o->z_warn))
      rc = deap__fail(err, DEAP_EPARSE, path, 0, 0, "options", "stretch_min >= 1, rate_tol and "
                      "level_tol >= 0, 0 < z_warn <= z_fail expected");
  }
  if (!rc) {
    const json_t *modes = json_object_get(cov, "modes");
    for (size_t i = 0; i < json_array_size(modes); i++) {
      deap_mode m;
      const char *t = json_string_value(json_array_get(modes, i));
      if (t && !deap_mode_parse(t, &m)) ref->modes_tested[m] = 1;
    }
    pair(cov, "loading_rate_per_s", &ref->loading_rate_min, &ref->loading_rate_max);
    pair(cov, "tensile_rate_per_s", &ref->tensile_rate_min, &ref->tensile_rate_max);
    ref->tensile_stretch_max = get_num(cov, "tensile_stretch_max");
    double lo;
    pair(cov, "loading_stretch_window", &lo, &ref->loading_stretch_hi);
    pair(cov, "ramp_rate_per_s", &ref->ramp_rate_min, &ref->ramp_rate_max);
    pair(cov, "hold_stretch", &ref->relax_stretch_min, &ref->relax_stretch_max);
    ref->relax_hold_min_s = get_num(cov, "hold_time_max_s");
    for (int k = 0; k < DEAP_REF_N_MEASURES; k++) {
      const json_t *j = json_object_get(sc, MEASURE_KEY[k]);
      read_scatter(j, &ref->scatter[k]);
      if (ref->scatter[k].n && !(ref->scatter[k].sd > 0))
        rc = deap__fail(err, DEAP_EPARSE, path, 0, 0, MEASURE_KEY[k], "scatter.%s.sd must be > 0",
                        MEASURE_KEY[k]);
    }
    ref->n_specimens = json_array_size(sp);
    for (size_t i = 0; i < ref->n_specimens; i++) read_specimen(json_array_get(sp, i), &ref->specimen[i]);
  }
  json_decref(root);
  return rc;
}
