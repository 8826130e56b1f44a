/* Sweeps with the cycle engine: energy vs pre-stretch (paper figure 5), the operating area in the
 * (lp, lact) plane with each limit's margin (figure 4), power vs frequency. Tables go out as CSV or
 * JSON through the atomic writer. */
#include "deapfit/io.h"
#include "deapfit/sim.h"
#include "internal.h"
#include "sim_result_internal.h"

#include <jansson.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>

int deap_sweep_parse(const char *name, deap_sweep_kind *kind) {
  static const struct { const char *name; deap_sweep_kind kind; } names[] = {
      {"prestretch", DEAP_SWEEP_PRESTRETCH}, {"area", DEAP_SWEEP_AREA},
      {"frequency", DEAP_SWEEP_FREQUENCY}};
  if (!name) return DEAP_EINVAL;
  for (size_t i = 0; i < sizeof names / sizeof names[0]; i++)
    if (strcasecmp(name, names[i].name) == 0) {
      *kind = names[i].kind;
      return DEAP_OK;
    }
  return DEAP_EINVAL;
}

deap_sweep_options deap_sweep_default_options(void) {
  deap_sim_options sim = deap_sim_default_options();
  sim.dynamics = DEAP_DYNAMICS_AUTO;
  return (deap_sweep_options){.lp_min = 1.5, .lp_max = 6.0, .n_lp = 19,
                              .lact_min = 1.05, .lact_max = 4.0, .n_lact = 40,
                              .f_min_Hz = 0.1, .f_max_Hz = 100.0, .n_f = 13,
                              .field_fraction = 1.0, .sim = sim};
}

void deap_table_free(deap_table *t) {
  if (!t) return;
  free(t->data);
  t->data = NULL;
  t->n_rows = 0;
}

static const char *const cols_prestretch[] = {
    "prestretch", "stretch_act", "stretch_max", "voltage_V", "field_V_per_m",
    "capacitance_max_F", "capacitance_min_F", "energy_converted_J", "energy_harvested_J",
    "energy_density_J_per_kg", "dissipated_J", "first_limit", "completed"};
static const char *const cols_area[] = {
    "prestretch", "stretch_act", "voltage_V", "margin_rupture", "margin_breakdown",
    "margin_pull_in", "margin_loss_of_tension", "energy_harvested_J", "first_limit",
    "feasible"};
static const char *const cols_frequency[] = {
    "frequency_Hz", "energy_harvested_J", "power_W", "power_constant_energy_W", "dissipated_J",
    "leakage_loss_J", "quasi_static", "first_limit", "completed"};

#define NCOL(a) (sizeof(a) / sizeof(a)[0])

/* First-limit code of a run: 0 none, 1 + limit id. A point whose scene is refused at the start
 * is the field at lmax above breakdown (the other scene checks cannot fail here: the sweep
 * ranges are checked, and the prestretch sweep reaches lp * lact = sqrt(rupture_area_stretch),
 * at most the stretch cap); no equilibrium is pull-in. */
static double limit_code(int rc, const deap_sim_result *r) {
  if (rc == DEAP_ESCENE) return 1 + DEAP_LIMIT_BREAKDOWN;
  if (rc == DEAP_EUNSTABLE) return 1 + DEAP_LIMIT_PULL_IN;
  return r->first_limit < 0 ? 0 : 1 + r->first_limit;
}

static int run_point(const deap_material *mat, const deap_scene *s, const deap_sim_options *o,
                     deap_sim_result *r, deap_error *err) {
  const int rc = deap_simulate(mat, s, o, r, NULL);
  if (rc == DEAP_OK || rc == DEAP_EUNSTABLE || rc == DEAP_ESCENE || rc == DEAP_ENOCONV) return rc;
  return deap__fail(err, rc, NULL, 0, 0, NULL, "sweep point failed: %s", deap_strerror(rc));
}

int deap_sweep(const deap_material *mat, const deap_scene *base, deap_sweep_kind kind,
               const deap_sweep_options *opts, deap_table *t, deap_error *err) {
  const deap_sweep_options o = opts ? *opts : deap_sweep_default_options();
  memset(t, 0, sizeof *t);
  int rc = deap_scene_validate(base, err);
  if (rc) return rc;
  if (kind == DEAP_SWEEP_PRESTRETCH || kind == DEAP_SWEEP_AREA) {
    if (base->actuation != DEAP_ACTUATION_MECHANICAL)
      return DEAP_FAIL(err, DEAP_ESCENE, "pre-stretch and area sweeps need mechanical actuation");
    if (!(o.lp_min >= 1 && o.lp_max >= o.lp_min && o.n_lp >= 1))
      return DEAP_FAIL(err, DEAP_EINVAL, "bad pre-stretch range %g..%g (%d points)", o.lp_min,
                       o.lp_max, o.n_lp);
  }
  size_t rows, ncol;
  switch (kind) {
  case DEAP_SWEEP_PRESTRETCH: rows = (size_t)o.n_lp; ncol = NCOL(cols_prestretch); t->columns = cols_prestretch; break;
  case DEAP_SWEEP_AREA:
    if (!(o.lact_min >= 1 && o.lact_max >= o.lact_min && o.n_lact >= 1))
      return DEAP_FAIL(err, DEAP_EINVAL, "bad stretch range %g..%g", o.lact_min, o.lact_max);
    if (o.lp_max * o.lact_max > DEAP_SCENE_STRETCH_CAP)
      return DEAP_FAIL(err, DEAP_EINVAL, "the area sweep reaches lp * lact = %g, beyond the %g a "
                       "scene may reach", o.lp_max * o.lact_max, DEAP_SCENE_STRETCH_CAP);
    rows = (size_t)o.n_lp * (size_t)o.n_lact; ncol = NCOL(cols_area); t->columns = cols_area; break;
  case DEAP_SWEEP_FREQUENCY:
    if (!(o.f_min_Hz > 0 && o.f_max_Hz >= o.f_min_Hz && o.n_f >= 1))
      return DEAP_FAIL(err, DEAP_EINVAL, "bad frequency range %g..%g", o.f_min_Hz, o.f_max_Hz);
    rows = (size_t)o.n_f; ncol = NCOL(cols_frequency); t->columns = cols_frequency; break;
  default: return DEAP_FAIL(err, DEAP_EINVAL, "unknown sweep kind %d", (int)kind);
  }
  t->data = calloc(rows * ncol, sizeof *t->data);
  if (!t->data) return DEAP_FAIL(err, DEAP_ENOMEM, "out of memory");
  t->n_rows = rows;
  t->n_cols = ncol;
  /* The field the base scene applies at lmax: kept when pre-stretch and stretch vary. */
  const double lmax0 = deap_scene_lmax(base);
  const double field0 = base->voltage_V * lmax0 * lmax0 / base->thickness_m;
  deap_sim_result r;
  for (size_t i = 0; i < rows; i++) {
    double *row = t->data + i * ncol;
    deap_scene s = *base;
    if (kind == DEAP_SWEEP_FREQUENCY) {
      const double f = o.n_f == 1 ? o.f_min_Hz
                                  : o.f_min_Hz * pow(o.f_max_Hz / o.f_min_Hz, (double)i / (o.n_f - 1));
      s.frequency_Hz = f;
      rc = run_point(mat, &s, &o.sim, &r, err);
      if (rc != DEAP_OK && rc != DEAP_EUNSTABLE && rc != DEAP_ESCENE && rc != DEAP_ENOCONV) goto fail;
      const int ok = rc == DEAP_OK;
      row[0] = f;
      row[1] = ok ? r.energy_harvested_J : NAN;
      row[2] = ok ? r.power_W : NAN;
      row[3] = NAN; /* filled below from the first row's energy */
      row[4] = ok ? r.dissipated_J : NAN;
      row[5] = ok ? r.leakage_loss_J : NAN;
      row[6] = ok ? r.quasi_static : NAN;
      row[7] = limit_code(rc, &r);
      row[8] = ok;
      continue;
    }
    const size_t ilp = kind == DEAP_SWEEP_AREA ? i / (size_t)o.n_lact : i;
    const double lp = o.n_lp == 1 ? o.lp_min : o.lp_min + (o.lp_max - o.lp_min) * ilp / (o.n_lp - 1);
    double lact;
    if (kind == DEAP_SWEEP_AREA) {
      const size_t ia = i % (size_t)o.n_lact;
      lact = o.n_lact == 1 ? o.lact_min : o.lact_min + (o.lact_max - o.lact_min) * ia / (o.n_lact - 1);
    } else {
      lact = sqrt(base->rupture_area_stretch) / lp; /* stretched to the rupture limit */
    }
    s.prestretch = lp;
    s.stretch_act = lact;
    const double lmax = lp * lact;
    /* poling field: the base field, capped by breakdown at lmax (prestretch sweep: a fraction of
     * the breakdown field, the paper's "submitted to the limit voltage") */
    double E = kind == DEAP_SWEEP_PRESTRETCH ? o.field_fraction * deap_scene_breakdown_field(&s, lmax)
                                             : field0;
    s.voltage_V = E * s.thickness_m / (lmax * lmax);
    if (lact < 1) {
      for (size_t j = 0; j < ncol; j++) row[j] = NAN;
      row[0] = lp;
      row[1] = lact;
      if (kind == DEAP_SWEEP_PRESTRETCH) { row[11] = 1 + DEAP_LIMIT_RUPTURE; row[12] = 0; }
      else { row[8] = 1 + DEAP_LIMIT_RUPTURE; row[9] = 0; }
      continue;
    }
    rc = run_point(mat, &s, &o.sim, &r, err);
    if (rc != DEAP_OK && rc != DEAP_EUNSTABLE && rc != DEAP_ESCENE && rc != DEAP_ENOCONV) goto fail;
    const int ok = rc == DEAP_OK;
    if (kind == DEAP_SWEEP_PRESTRETCH) {
      const double v[] = {lp, lact, lmax, s.voltage_V, E,
                          ok ? r.capacitance_max_F : NAN, ok ? r.capacitance_min_F : NAN,
                          ok ? r.energy_converted_J : NAN, ok ? r.energy_harvested_J : NAN,
                          ok ? r.energy_density_J_per_kg : NAN, ok ? r.dissipated_J : NAN,
                          limit_code(rc, &r), ok};
      memcpy(row, v, sizeof v);
    } else {
      const double rupture = 1 - lmax * lmax / s.rupture_area_stretch;
      const double v[] = {lp, lact, s.voltage_V, rupture,
                          rc == DEAP_ESCENE ? -1 : r.margin[DEAP_LIMIT_BREAKDOWN],
                          rc == DEAP_EUNSTABLE ? -1 : rc == DEAP_ESCENE ? NAN : r.margin[DEAP_LIMIT_PULL_IN],
                          rc == DEAP_ESCENE ? NAN : r.margin[DEAP_LIMIT_TENSION],
                          ok ? r.energy_harvested_J : NAN, limit_code(rc, &r),
                          ok && r.first_limit < 0 && rupture >= -1e-9};
      memcpy(row, v, sizeof v);
    }
  }
  if (kind == DEAP_SWEEP_FREQUENCY && rows > 0) {
    /* The paper's assumption: energy per cycle independent of frequency (first row's energy). */
    const double E0 = t->data[1];
    for (size_t i = 0; i < rows; i++) t->data[i * ncol + 3] = E0 * t->data[i * ncol + 0];
  }
  return DEAP_OK;
fail:
  deap_table_free(t);
  return rc;
}

/* The "first_limit" column holds limit_code(); files give the limit's name instead ("none",
 * "rupture", ...). NULL for other columns or a missing value. */
static const char *limit_label(const deap_table *t, size_t col, double v) {
  if (strcmp(t->columns[col], "first_limit") != 0 || !isfinite(v)) return NULL;
  return v < 0.5 ? "none" : deap_limit_name((int)lround(v) - 1);
}

static int ends_with(const char *s, const char *suf) {
  const size_t n = strlen(s), m = strlen(suf);
  return n >= m && strcasecmp(s + n - m, suf) == 0;
}

int deap_table_write(const char *path, const deap_table *t, int json, int overwrite,
                     deap_error *err) {
  if (!path || !t) return DEAP_FAIL(err, DEAP_EINVAL, "no path or table");
  if (!json && strcmp(path, "-") != 0 && !ends_with(path, ".csv")) json = 1;
  deap_atomic_file *f;
  int rc = deap_atomic_open(path, overwrite, &f, err);
  if (rc) return rc;
  FILE *out = deap_atomic_stream(f);
  if (json) {
    json_t *root = json_object(), *cols = json_array(), *rows = json_array();
    for (size_t j = 0; j < t->n_cols; j++) json_array_append_new(cols, json_string(t->columns[j]));
    for (size_t i = 0; i < t->n_rows; i++) {
      json_t *row = json_array();
      for (size_t j = 0; j < t->n_cols; j++) {
        const double v = t->data[i * t->n_cols + j];
        const char *label = limit_label(t, j, v);
        json_array_append_new(row, label ? json_string(label) : isfinite(v) ? json_real(v) : json_null());
      }
      json_array_append_new(rows, row);
    }
    json_object_set_new(root, "schema", json_string("deapfit.sweep/1"));
    json_object_set_new(root, "columns", cols);
    json_object_set_new(root, "rows", rows);
    char *text = json_dumps(root, JSON_INDENT(1) | JSON_REAL_PRECISION(10));
    json_decref(root);
    if (!text) {
      deap_atomic_abort(f);
      return DEAP_FAIL(err, DEAP_ENOMEM, "out of memory");
    }
    fputs(text, out);
    fputc('\n', out);
    free(text);
  } else {
    for (size_t j = 0; j < t->n_cols; j++) fprintf(out, "%s%s", j ? "," : "", t->columns[j]);
    fputc('\n', out);
    for (size_t i = 0; i < t->n_rows; i++) {
      for (size_t j = 0; j < t->n_cols; j++) {
        const double v = t->data[i * t->n_cols + j];
        const char *label = limit_label(t, j, v);
        if (label) fprintf(out, "%s%s", j ? "," : "", label);
        else if (isfinite(v)) fprintf(out, "%s%.10g", j ? "," : "", v);
        else fprintf(out, "%s", j ? "," : "");
      }
      fputc('\n', out);
    }
  }
  return deap_atomic_commit(f, err);
}
