/* Checking a batch against a reference set. Model form: each criterion is the largest difference
 * over a grid divided by the combined band sqrt(sd_batch^2 + sd_ref^2 + (tol * ref)^2), where the
 * standard deviations are the delta method on each set's covariance (exact for the stress, which
 * is linear in C). QA form: the reference's prediction of the measured histories, as a relative
 * RMS deviation. */
#include "deapfit/check.h"
#include "internal.h"
#include "uq_result_internal.h"

#include <jansson.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define MP DEAP_UQ_MAX_P
#define GRID 41

const char *deap_verdict_name(deap_verdict v) {
  return v == DEAP_PASS ? "PASS" : v == DEAP_WARN ? "WARN" : "FAIL";
}

deap_check_options deap_check_default_options(void) {
  return (deap_check_options){.z_warn = 2, .z_fail = 3, .model_tol = 0.10, .rms_warn = 0.15,
                              .rms_fail = 0.30, .stretch_max = 0, .relax_t_min_s = 1,
                              .relax_t_max_s = 1800, .scene = NULL, .ref_stretch_max = 0,
                              .ref_modes = 0};
}

static deap_check_criterion *add(deap_check_report *rep, const char *name, double metric,
                                 double warn, double fail) {
  deap_check_criterion *c = &rep->crit[rep->n_criteria++];
  deap__strlcpy(c->name, name, sizeof c->name);
  c->metric = metric;
  c->warn = warn;
  c->fail = fail;
  c->verdict = !(metric <= fail) ? DEAP_FAIL : metric > warn ? DEAP_WARN : DEAP_PASS;
  if (c->verdict > rep->verdict) rep->verdict = c->verdict;
  return c;
}

/* Nominal stress of dist's instantaneous Yeoh model at stretch l and its delta-method sd. */
static double stress_sd(const deap_param_dist *d, deap_mode mode, double l, double *sd) {
  const double C[DEAP_YEOH_N] = {d->material.C10, d->material.C20, d->material.C30};
  double b[DEAP_YEOH_N], var = 0;
  const double P = deap_yeoh_stress(mode, C, l, b, NULL);
  for (int i = 0; i < DEAP_YEOH_N; i++)
    for (int j = 0; j < DEAP_YEOH_N; j++) var += b[i] * d->covariance[i * MP + j] * b[j];
  *sd = sqrt(fmax(var, 0));
  return P;
}

/* G(t) and its delta-method sd. */
static double relax_sd(const deap_param_dist *d, double t, double *sd) {
  const deap_material *m = &d->material;
  double G = 1, grad[MP] = {0}, var = 0;
  for (int k = 0; k < m->n_prony; k++) {
    const double e = exp(-t / m->tau[k]);
    G -= m->g[k] * (1 - e);
    grad[DEAP_YEOH_N + 2 * k] = e - 1;
    grad[DEAP_YEOH_N + 2 * k + 1] = -m->g[k] * e * t / (m->tau[k] * m->tau[k]);
  }
  for (size_t i = 0; i < d->n; i++)
    for (size_t j = 0; j < d->n; j++) var += grad[i] * d->covariance[i * MP + j] * grad[j];
  *sd = sqrt(fmax(var, 0));
  return G;
}

static int valid_mode(const deap_check_options *o, deap_mode m) {
  return !o->ref_modes || (o->ref_modes & (1u << m));
}

static double combined(double sb, double sr, double tol, double ref) {
  return sqrt(sb * sb + sr * sr + tol * tol * ref * ref);
}

static void curve(const deap_param_dist *b, const deap_param_dist *r, deap_mode mode, double lmax,
                  const deap_check_options *o, deap_check_report *rep) {
  double worst = 0, at = 1, diff = 0;
  for (int i = 1; i < GRID; i++) {
    const double l = 1 + (lmax - 1) * i / (GRID - 1);
    double sb, sr;
    const double pb = stress_sd(b, mode, l, &sb), pr = stress_sd(r, mode, l, &sr);
    const double z = fabs(pb - pr) / combined(sb, sr, o->model_tol, pr);
    if (!(z <= worst)) worst = z, at = l, diff = pb - pr;
  }
  char name[64];
  snprintf(name, sizeof name, "%s stress", deap_mode_get(mode)->name);
  deap_check_criterion *c = add(rep, name, worst, o->z_warn, o->z_fail);
  snprintf(c->detail, sizeof c->detail, "largest at stretch %.3g: batch - reference = %.4g kPa "
           "(instantaneous Yeoh curves, stretch 1 to %.3g)", at, diff / 1e3, lmax);
}

static void relaxation(const deap_param_dist *b, const deap_param_dist *r,
                       const deap_check_options *o, deap_check_report *rep) {
  double worst = 0, at = 0, diff = 0;
  const double t0 = o->relax_t_min_s, t1 = o->relax_t_max_s;
  for (int i = 0; i < GRID; i++) {
    const double t = t0 * pow(t1 / t0, (double)i / (GRID - 1));
    double sb, sr;
    const double gb = relax_sd(b, t, &sb), gr = relax_sd(r, t, &sr);
    const double z = fabs(gb - gr) / combined(sb, sr, o->model_tol, gr);
    if (!(z <= worst)) worst = z, at = t, diff = gb - gr;
  }
  deap_check_criterion *c = add(rep, "relaxation function", worst, o->z_warn, o->z_fail);
  snprintf(c->detail, sizeof c->detail, "largest at t = %.3g s: G batch - G reference = %.4g "
           "(%.3g s to %.3g s)", at, diff, t0, t1);
}

static int energy(const deap_param_dist *b, const deap_param_dist *r, const deap_check_options *o,
                  deap_check_report *rep, deap_error *err) {
  deap_scene scene;
  if (o->scene) scene = *o->scene;
  else deap_scene_default(&scene);
  deap_uq_options uo = deap_uq_default_options();
  uo.n_samples = 0;
  deap_uq_result *rb = malloc(sizeof *rb), *rr = malloc(sizeof *rr);
  int rc = !rb || !rr ? DEAP_FAIL(err, DEAP_ENOMEM, "out of memory") : 0;
  if (!rc) rc = deap_uq_propagate(b, &scene, &uo, rb, err);
  if (!rc) rc = deap_uq_propagate(r, &scene, &uo, rr, err);
  if (!rc) {
    const deap_uq_output *eb = &rb->out[DEAP_UQ_ENERGY_HARVESTED], *er = &rr->out[DEAP_UQ_ENERGY_HARVESTED];
    const double sb = isfinite(eb->sd_delta) ? eb->sd_delta : 0, sr = isfinite(er->sd_delta) ? er->sd_delta : 0;
    const double z = fabs(eb->value - er->value) / combined(sb, sr, o->model_tol, er->value);
    deap_check_criterion *c = add(rep, "scene energy", z, o->z_warn, o->z_fail);
    snprintf(c->detail, sizeof c->detail, "%s: batch %.4g mJ +- %.2g, reference %.4g mJ +- %.2g",
             scene.name, eb->value * 1e3, sb * 1e3, er->value * 1e3, sr * 1e3);
  }
  free(rb);
  free(rr);
  return rc;
}

static void params_table(const deap_param_dist *b, const deap_param_dist *r, deap_check_report *rep) {
  rep->n_params = DEAP_YEOH_N + 1;
  for (size_t i = 0; i < DEAP_YEOH_N; i++) {
    deap_check_param *p = &rep->param[i];
    deap_uq_param_name(i, p->name, sizeof p->name);
    const double cb[DEAP_YEOH_N] = {b->material.C10, b->material.C20, b->material.C30};
    const double cr[DEAP_YEOH_N] = {r->material.C10, r->material.C20, r->material.C30};
    p->batch = cb[i];
    p->ref = cr[i];
    p->batch_sd = sqrt(b->covariance[i * MP + i]);
    p->ref_sd = sqrt(r->covariance[i * MP + i]);
    p->batch_flagged = b->flagged[i];
    p->ref_flagged = r->flagged[i];
  }
  deap_check_param *p = &rep->param[DEAP_YEOH_N];
  deap__strlcpy(p->name, "g_inf", sizeof p->name);
  p->batch = deap_material_g_inf(&b->material);
  p->ref = deap_material_g_inf(&r->material);
  p->batch_sd = p->ref_sd = NAN;
}

int deap_check_models(const deap_param_dist *batch, const deap_param_dist *ref,
                      const deap_check_options *opt, deap_check_report *rep, deap_error *err) {
  const deap_check_options o = opt ? *opt : deap_check_default_options();
  memset(rep, 0, sizeof *rep);
  double lmax = o.stretch_max;
  for (int m = 0; !(lmax > 1) && m < DEAP_N_MODES; m++)
    if (batch->fitted_stretch_max[m] > lmax) lmax = batch->fitted_stretch_max[m];
  if (!(lmax > 1)) lmax = 2;
  if (o.ref_stretch_max > 1 && lmax > o.ref_stretch_max) lmax = o.ref_stretch_max;
  if (valid_mode(&o, DEAP_MODE_UNIAXIAL)) curve(batch, ref, DEAP_MODE_UNIAXIAL, lmax, &o, rep);
  if (valid_mode(&o, DEAP_MODE_EQUIBIAXIAL)) curve(batch, ref, DEAP_MODE_EQUIBIAXIAL, lmax, &o, rep);
  relaxation(batch, ref, &o, rep);
  params_table(batch, ref, rep);
  return energy(batch, ref, &o, rep, err);
}

int deap_check_records(const deap_param_dist *ref, const deap_record *const *records, size_t n,
                       const deap_check_options *opt, deap_check_report *rep, deap_error *err) {
  const deap_check_options o = opt ? *opt : deap_check_default_options();
  memset(rep, 0, sizeof *rep);
  if (n == 0 || n > (DEAP_CHECK_MAX_CRIT - 4))
    return DEAP_FAIL(err, DEAP_EINVAL, "check: 1 to %d records, got %zu", (DEAP_CHECK_MAX_CRIT - 4), n);
  for (size_t f = 0; f < n; f++) {
    const deap_record *rec = records[f];
    if (!valid_mode(&o, rec->mode) || (o.ref_stretch_max > 1 && rec->stretch && rec->peak_stretch > o.ref_stretch_max))
      continue; /* outside the reference's valid range: not compared */
    if (!rec->stretch || (!rec->time && ref->material.n_prony > 0))
      return deap__fail(err, DEAP_EINVAL, rec->path, 0, 0, NULL,
                       "the reference model needs a stretch %scolumn to predict this test",
                       rec->stretch ? "history with a time " : "");
    double *P = malloc(rec->n * sizeof *P);
    if (!P) return DEAP_FAIL(err, DEAP_ENOMEM, "out of memory");
    int rc = 0;
    if (ref->material.n_prony > 0) rc = deap_qlv_stress(&ref->material, rec->mode, rec->time, rec->stretch, rec->n, P, NULL);
    else {
      const double C[DEAP_YEOH_N] = {ref->material.C10, ref->material.C20, ref->material.C30};
      for (size_t i = 0; i < rec->n; i++) P[i] = deap_yeoh_stress(rec->mode, C, rec->stretch[i], NULL, NULL);
    }
    double num = 0, den = 0, worst = 0;
    size_t at = 0;
    for (size_t i = 0; !rc && i < rec->n; i++) {
      const double d = P[i] - rec->stress[i];
      num += d * d;
      den += rec->stress[i] * rec->stress[i];
      if (fabs(d) > worst) worst = fabs(d), at = i;
    }
    free(P);
    if (rc) return deap__fail(err, DEAP_EINVAL, rec->path, 0, 0, NULL, "the model cannot be evaluated here");
    char name[64];
    const char *base = strrchr(rec->path, '/');
    snprintf(name, sizeof name, "prediction of %.45s", base ? base + 1 : rec->path);
    deap_check_criterion *c = add(rep, name, den > 0 ? sqrt(num / den) : INFINITY, o.rms_warn, o.rms_fail);
    snprintf(c->detail, sizeof c->detail, "relative RMS deviation; largest %.4g kPa at line %ld "
             "(stretch %.4g)", worst / 1e3, rec->line ? rec->line[at] : (long)at + 1, rec->stretch[at]);
  }
  if (!rep->n_criteria)
    return DEAP_FAIL(err, DEAP_EINVAL, "check: no file inside the reference's valid range (stretch "
                     "to %.3g, its modes)", o.ref_stretch_max);
  return 0;
}

char *deap_check_report_to_json(const deap_check_report *rep, const char *reference) {
  json_t *root = json_object();
  if (!root) return NULL;
  json_object_set_new(root, "schema", json_string("deapfit.check/1"));
  json_object_set_new(root, "reference", json_string(reference ? reference : ""));
  json_object_set_new(root, "verdict", json_string(deap_verdict_name(rep->verdict)));
  json_t *cr = json_array();
  for (size_t i = 0; i < rep->n_criteria; i++) {
    const deap_check_criterion *c = &rep->crit[i];
    json_t *o = json_object();
    json_object_set_new(o, "name", json_string(c->name));
    json_object_set_new(o, "verdict", json_string(deap_verdict_name(c->verdict)));
    json_object_set_new(o, "metric", isfinite(c->metric) ? json_real(c->metric) : json_null());
    json_object_set_new(o, "warn_above", json_real(c->warn));
    json_object_set_new(o, "fail_above", json_real(c->fail));
    json_object_set_new(o, "detail", json_string(c->detail));
    json_array_append_new(cr, o);
  }
  json_object_set_new(root, "criteria", cr);
  json_t *pa = json_array();
  for (size_t i = 0; i < rep->n_params; i++) {
    const deap_check_param *p = &rep->param[i];
    json_t *o = json_object();
    json_object_set_new(o, "name", json_string(p->name));
    json_object_set_new(o, "batch", isfinite(p->batch) ? json_real(p->batch) : json_null());
    json_object_set_new(o, "batch_stderr", isfinite(p->batch_sd) ? json_real(p->batch_sd) : json_null());
    json_object_set_new(o, "batch_identified", json_boolean(!p->batch_flagged));
    json_object_set_new(o, "reference_identified", json_boolean(!p->ref_flagged));
    json_object_set_new(o, "reference", isfinite(p->ref) ? json_real(p->ref) : json_null());
    json_object_set_new(o, "reference_stderr", isfinite(p->ref_sd) ? json_real(p->ref_sd) : json_null());
    json_array_append_new(pa, o);
  }
  json_object_set_new(root, "parameters", pa);
  json_object_set_new(root, "parameters_note",
                      json_string("shown for information; they do not decide (the parameters are correlated)"));
  char *text = json_dumps(root, JSON_INDENT(2) | JSON_REAL_PRECISION(8));
  json_decref(root);
  return text;
}
