/* A batch against a reference built from replicates (check_reference.c): each batch record's
 * measures against the reference model's prediction of its own history, inside the reference's
 * coverage only, and per measure the batch mean against a band from the reference's measured
 * specimen scatter. Each batch specimen is compared with the reference mean at its rate (its
 * rate group's mean of n_g specimens, or two neighbouring groups' interpolated in ln rate with
 * weights w_ig); the band of the batch mean of n is sd sqrt(1/n + sum_g (W_g / n)^2 / n_g),
 * W_g = sum_i w_ig: the batch's own scatter plus the uncertainty of the reference means. The model's
 * parameter uncertainty cancels (reference and batch are measured against the same model). */
#include "deapfit/check.h"
#include "internal.h"

#include <jansson.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

static const char *const CRIT_NAME[DEAP_REF_N_MEASURES] = {"loading stress", "relaxation ratio"};

static int in_range(double v, double lo, double hi, double tol) {
  return isfinite(v) && v >= lo / (1 + tol) && v <= hi * (1 + tol);
}

/* The reference mean of a measure at rate as weights on the rate groups' means: one group
 * within rate_tol of the rate (or beyond the extreme groups), else linear in ln rate between
 * the two neighbouring groups. */
static double ref_mean_at(const deap_ref_scatter *sc, double rate, double tol, double w[DEAP_REF_MAX_GROUPS]) {
  for (size_t g = 0; g < DEAP_REF_MAX_GROUPS; g++) w[g] = 0;
  size_t hi = 0;
  while (hi < sc->n_groups && sc->group[hi].rate_per_s < rate) hi++;
  for (size_t g = 0; g < sc->n_groups; g++)
    if (in_range(rate, sc->group[g].rate_per_s, sc->group[g].rate_per_s, tol)) hi = g, w[g] = 1;
  if (w[hi] == 0) {
    if (hi == 0 || hi == sc->n_groups) {
      hi = hi ? hi - 1 : 0;
      w[hi] = 1;
    } else {
      const double a = log(sc->group[hi - 1].rate_per_s), b = log(sc->group[hi].rate_per_s);
      w[hi] = (log(rate) - a) / (b - a);
      w[hi - 1] = 1 - w[hi];
    }
  }
  double mean = 0;
  for (size_t g = 0; g < sc->n_groups; g++) mean += w[g] * sc->group[g].mean;
  return mean;
}

/* Measure one batch record inside the coverage: NAN measures where not covered, with a note. */
static int measure_covered(const deap_reference *ref, const deap_record *rec, deap_ref_specimen *s,
                           deap_error *err) {
  const deap_reference_options *o = &ref->options;
  const int relax = rec->kind == DEAP_TEST_RELAXATION;
  int rc = deap_ref_specimen_measure(&ref->material, rec, o, ref->loading_stretch_hi,
                                     ref->relax_hold_min_s, s, err);
  if (rc) return rc;
  char why[128] = "";
  if (!ref->modes_tested[rec->mode]) {
    snprintf(why, sizeof why, "%s: mode never tested in the reference", deap_mode_get(rec->mode)->name);
    for (int m = 0; m < DEAP_REF_N_MEASURES; m++) s->measure[m] = NAN;
  } else {
    if (relax && !in_range(s->stretch_peak, ref->relax_stretch_min, ref->relax_stretch_max, o->level_tol)) {
      snprintf(why, sizeof why, "hold stretch %.3g outside the reference's %.3g-%.3g", s->stretch_peak,
               ref->relax_stretch_min, ref->relax_stretch_max);
      s->measure[DEAP_MEASURE_RATIO] = NAN;
    }
    const size_t len = strlen(why);
    if (!in_range(s->rate_per_s, ref->loading_rate_min, ref->loading_rate_max, o->rate_tol)) {
      snprintf(why + len, sizeof why - len, "%sloading rate %.3g /s outside the reference's %.3g-%.3g /s",
               len ? "; " : "", s->rate_per_s, ref->loading_rate_min, ref->loading_rate_max);
      s->measure[DEAP_MEASURE_LOADING] = NAN;
    } else if (!(s->stretch_hi >= o->stretch_min + 0.05)) {
      snprintf(why + len, sizeof why - len, "%sloading below stretch %.3g only", len ? "; " : "",
               o->stretch_min + 0.05);
      s->measure[DEAP_MEASURE_LOADING] = NAN;
    } else if (s->stretch_hi < ref->loading_stretch_hi * 0.99) {
      snprintf(why + len, sizeof why - len, "%sloading compared to its peak stretch %.3g, below the "
               "reference's window (to %.3g)", len ? "; " : "", s->stretch_hi, ref->loading_stretch_hi);
    }
  }
  if (why[0]) deap__strlcpy(s->note, why, sizeof s->note);
  return 0;
}

static void judge(const deap_reference *ref, deap_ref_measure_id m, deap_qa_report *rep) {
  const deap_ref_scatter *sc = &ref->scatter[m];
  const deap_reference_options *o = &ref->options;
  deap_qa_criterion *c = &rep->crit[m];
  memset(c, 0, sizeof *c);
  deap__strlcpy(c->name, CRIT_NAME[m], sizeof c->name);
  c->batch_mean = c->band_sd = c->warn = c->fail = c->detect_warn = c->detect_fail = NAN;
  double W[DEAP_REF_MAX_GROUPS] = {0}, w[DEAP_REF_MAX_GROUPS], sum = 0;
  for (size_t i = 0; i < rep->n_specimens; i++) {
    const deap_ref_specimen *s = &rep->specimen[i];
    if (m == DEAP_MEASURE_RATIO && s->kind != DEAP_TEST_RELAXATION) continue;
    if (!isfinite(s->measure[m]) || !sc->n) {
      c->n_not_covered++;
      continue;
    }
    sum += s->measure[m] - ref_mean_at(sc, s->rate_per_s, o->rate_tol, w);
    for (size_t g = 0; g < sc->n_groups; g++) W[g] += w[g];
    c->n++;
  }
  c->covered = c->n > 0;
  if (!c->covered) {
    snprintf(c->detail, sizeof c->detail, sc->n ? "not covered: no batch specimen inside the "
             "reference's coverage (%zu outside)" : "not covered: the reference has no specimen of "
             "this measure (%zu in the batch)", c->n_not_covered);
    return;
  }
  const double n = (double)c->n;
  double ref_part = 0;
  for (size_t g = 0; g < sc->n_groups; g++) ref_part += (W[g] / n) * (W[g] / n) / (double)sc->group[g].n;
  c->batch_mean = sum / n;
  c->band_sd = sc->sd * sqrt(1 / n + ref_part);
  c->warn = o->z_warn * c->band_sd;
  c->fail = o->z_fail * c->band_sd;
  if (m != DEAP_MEASURE_RATIO) {
    c->detect_warn = exp(c->warn) - 1;
    c->detect_fail = exp(c->fail) - 1;
  }
  const double a = fabs(c->batch_mean);
  c->verdict = !(a <= c->fail) ? DEAP_FAIL : a > c->warn ? DEAP_WARN : DEAP_PASS;
  if (snprintf(c->source, sizeof c->source, "band sd %.4g = specimen scatter %.4g x sqrt(1/%zu + %.3g, "
               "the reference means); %s; WARN above %.3g band sd (two-sided 5 %% false alarms), "
               "FAIL above %.3g (0.27 %%)", c->band_sd, sc->sd, c->n, ref_part, sc->how, o->z_warn,
               o->z_fail) >= (int)sizeof c->source)
    memcpy(c->source + sizeof c->source - 4, "...", 4); /* cut, and said so */
  snprintf(c->detail, sizeof c->detail, "batch mean %+.4f (x %.4f) over %zu specimen%s%s", c->batch_mean,
           exp(c->batch_mean), c->n, c->n == 1 ? "" : "s", c->n_not_covered ? "; others not covered" : "");
}

int deap_check_against(const deap_reference *ref, const deap_record *const *records, size_t n,
                       deap_qa_report *rep, deap_error *err) {
  memset(rep, 0, sizeof *rep);
  if (n == 0 || n > DEAP_REF_MAX_SPECIMENS)
    return DEAP_FAIL(err, DEAP_EINVAL, "check: 1 to %d records, got %zu", DEAP_REF_MAX_SPECIMENS, n);
  for (size_t i = 0; i < n; i++) {
    deap_ref_specimen *s = &rep->specimen[i];
    int rc = measure_covered(ref, records[i], s, err);
    if (rc) return rc == DEAP_EDATA ? DEAP_EINVAL : rc;
    for (size_t j = 0; j < ref->n_specimens; j++)
      if (!strcmp(ref->specimen[j].content_sha256, s->content_sha256))
        return deap__fail(err, DEAP_EINVAL, records[i]->path, 0, 0, NULL, "the same numbers as the "
                          "reference's specimen %s (content sha256 %.16s...): a batch cannot be its "
                          "own reference", ref->specimen[j].label, s->content_sha256);
    rep->n_specimens++;
  }
  for (int m = 0; m < DEAP_REF_N_MEASURES; m++) {
    judge(ref, (deap_ref_measure_id)m, rep);
    if (rep->crit[m].covered) {
      rep->covered_any = 1;
      if (rep->crit[m].verdict > rep->verdict) rep->verdict = rep->crit[m].verdict;
    }
  }
  return 0;
}

static json_t *num(double v) { return isfinite(v) ? json_real(v) : json_null(); }

char *deap_qa_report_to_json(const deap_qa_report *rep, const char *reference) {
  json_t *root = json_object(), *cr = json_array(), *sp = json_array();
  if (!root) return NULL;
  json_object_set_new(root, "schema", json_string("deapfit.qa/1"));
  json_object_set_new(root, "reference", json_string(reference ? reference : ""));
  json_object_set_new(root, "verdict", json_string(deap_verdict_name(rep->verdict)));
  json_object_set_new(root, "covered", json_boolean(rep->covered_any));
  for (int m = 0; m < DEAP_REF_N_MEASURES; m++) {
    const deap_qa_criterion *c = &rep->crit[m];
    json_t *o = json_object();
    json_object_set_new(o, "name", json_string(c->name));
    json_object_set_new(o, "verdict", json_string(c->covered ? deap_verdict_name(c->verdict) : "not covered"));
    json_object_set_new(o, "n", json_integer((json_int_t)c->n));
    json_object_set_new(o, "n_not_covered", json_integer((json_int_t)c->n_not_covered));
    json_object_set_new(o, "batch_mean", num(c->batch_mean));
    json_object_set_new(o, "band_sd", num(c->band_sd));
    json_object_set_new(o, "warn_above", num(c->warn));
    json_object_set_new(o, "fail_above", num(c->fail));
    json_object_set_new(o, "detection_limit_warn", num(c->detect_warn));
    json_object_set_new(o, "detection_limit_fail", num(c->detect_fail));
    json_object_set_new(o, "thresholds_from", json_string(c->source));
    json_object_set_new(o, "detail", json_string(c->detail));
    json_array_append_new(cr, o);
  }
  json_object_set_new(root, "criteria", cr);
  for (size_t i = 0; i < rep->n_specimens; i++) {
    const deap_ref_specimen *s = &rep->specimen[i];
    json_t *o = json_object();
    json_object_set_new(o, "file", json_string(s->label));
    json_object_set_new(o, "content_sha256", json_string(s->content_sha256));
    json_object_set_new(o, "rate_per_s", num(s->rate_per_s));
    json_object_set_new(o, "stretch_peak", num(s->stretch_peak));
    json_object_set_new(o, "loading", num(s->measure[DEAP_MEASURE_LOADING]));
    json_object_set_new(o, "ratio", num(s->measure[DEAP_MEASURE_RATIO]));
    if (s->note[0]) json_object_set_new(o, "note", json_string(s->note));
    json_array_append_new(sp, o);
  }
  json_object_set_new(root, "specimens", sp);
  char *text = json_dumps(root, JSON_INDENT(2) | JSON_REAL_PRECISION(8));
  json_decref(root);
  return text;
}
