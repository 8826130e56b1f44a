/* `deapfit measure TRACE.csv [--shunt OHM] [--json] [--compare PARAMS.json SCENE.json]`:
 * capacitances and converted energy of a bench trace, optionally against the simulator. */
#include "cli.h"
#include "cli_simulate.h"
#include "deapfit/measure.h"
#include "sim_result_internal.h"

#include <jansson.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

static void measure_usage(FILE *out) {
  fprintf(out,
          "Usage: deapfit measure TRACE.csv [--shunt OHM] [--json] [--compare PARAMS.json "
          "SCENE.json]\n"
          "  TRACE.csv is a bench trace: 'time [s]', 'voltage [V]' (across the active area) and\n"
          "  'current [uA]' (positive into the film), or 'shunt voltage [mV]' with --shunt.\n"
          "  --shunt OHM          the current channel is the voltage across a shunt of OHM ohm\n"
          "  --json               the results as JSON on stdout\n"
          "  --compare P.json S.json  simulate scene S on parameters P and print both side by side\n"
          "  --draws N            Monte Carlo draws for the uncertainties (default 200)\n"
          "  --seed N             seed of the Monte Carlo noise (default 1)\n"
          "Exit codes: 0 ok, 2 usage, 3 unreadable or unusable trace, 6 simulation failed.\n");
}

typedef struct row_desc {
  const char *key;
  const char *label;
  const char *unit; /* printed unit */
  double scale;     /* SI value x scale = printed value */
  size_t offset;    /* of the deap_estimate in deap_measure_result */
} row_desc;

#define ROW(key, label, unit, scale) \
  {#key, label, unit, scale, offsetof(deap_measure_result, key)}
static const row_desc rows[] = {
    ROW(capacitance_max_F, "capacitance max", "pF", 1e12),
    ROW(capacitance_min_F, "capacitance min", "pF", 1e12),
    ROW(capacitance_start_F, "capacitance at active start", "pF", 1e12),
    ROW(capacitance_end_F, "capacitance at active end", "pF", 1e12),
    ROW(charge_start_C, "charge at active start", "nC", 1e9),
    ROW(charge_moved_C, "charge moved (active phase)", "nC", 1e9),
    ROW(energy_converted_J, "energy 1/2 dC V^2 (const V)", "uJ", 1e6),
    ROW(energy_constant_charge_J, "energy 1/2 Q^2 d(1/C) (const Q)", "uJ", 1e6),
    ROW(energy_integrated_J, "energy -int V I dt (net)", "uJ", 1e6),
    ROW(leakage_conductance_S, "leakage conductance", "nS", 1e9),
    ROW(leakage_current_A, "leakage current at V", "nA", 1e9),
};
#define N_ROWS (sizeof rows / sizeof rows[0])

static const deap_estimate *row_value(const deap_measure_result *m, size_t k) {
  return (const deap_estimate *)((const char *)m + rows[k].offset);
}

/* The simulator's value for a measured row, NAN where it has none. */
static double predicted(const deap_sim_result *s, const char *key) {
  if (!strcmp(key, "capacitance_max_F")) return s->capacitance_max_F;
  if (!strcmp(key, "capacitance_min_F")) return s->capacitance_min_F;
  if (!strcmp(key, "charge_moved_C")) return s->charge_moved_C;
  if (!strcmp(key, "energy_converted_J")) return s->energy_converted_J;
  return NAN;
}

static void print_text(const char *path, const deap_measure_result *m, const deap_sim_result *s) {
  printf("trace %s: %zu rows; active phase lines %ld to %ld (%.6g s to %.6g s) at %.6g V "
         "(peak %.6g V)\n", path, m->n, m->active_start_line, m->active_end_line,
         m->active_start_s, m->active_end_s, m->voltage_active_V, m->voltage_peak_V);
  printf("current offset %.4g A before, %.4g A after (drift %.4g A/s); noise %.4g A; "
         "uncertainties from %d Monte Carlo draws of that noise\n", m->current_offset_A[0],
         m->current_offset_A[1], m->current_drift_A_per_s, m->current_noise_A, m->mc_draws);
  if (s) printf("  %-33s %14s %10s   %14s %9s\n", "", "measured", "stderr", "predicted", "rel.err");
  for (size_t k = 0; k < N_ROWS; ++k) {
    const deap_estimate *e = row_value(m, k);
    double f = rows[k].scale;
    printf("  %-33s %11.5g %s %10.3g", rows[k].label, e->value * f, rows[k].unit,
           e->std_error * f);
    double p = s ? predicted(s, rows[k].key) : NAN;
    if (isfinite(p))
      printf("   %11.5g %s %+8.2f%%", p * f, rows[k].unit, 100 * (e->value - p) / p);
    printf("\n");
  }
  if (s)
    printf("predicted energy is the simulator's energy_converted_J (-int 1/2 V^2 dC over the "
           "active phase); whether the measurement lies inside the prediction's interval "
           "needs the uncertainty module (not in this build)\n");
  if (m->notes[0]) printf("notes: %s\n", m->notes);
}

static json_t *num(double v) { return isfinite(v) ? json_real(v) : json_null(); }

static json_t *estimate_json(const deap_estimate *e) {
  json_t *o = json_object();
  json_object_set_new(o, "value", num(e->value));
  json_object_set_new(o, "stderr", num(e->std_error));
  json_t *ci = json_array();
  json_array_append_new(ci, num(e->ci95[0]));
  json_array_append_new(ci, num(e->ci95[1]));
  json_object_set_new(o, "ci95", ci);
  return o;
}

static int print_json(const char *path, const deap_measure_result *m, const deap_sim_result *s) {
  json_t *root = json_object();
  json_object_set_new(root, "schema", json_string("deapfit.measure/1"));
  json_object_set_new(root, "trace", json_string(path));
  json_object_set_new(root, "rows", json_integer((json_int_t)m->n));
  json_t *ph = json_object();
  json_object_set_new(ph, "active_start_line", json_integer(m->active_start_line));
  json_object_set_new(ph, "active_end_line", json_integer(m->active_end_line));
  json_object_set_new(ph, "active_start_s", num(m->active_start_s));
  json_object_set_new(ph, "active_end_s", num(m->active_end_s));
  json_object_set_new(ph, "voltage_active_V", num(m->voltage_active_V));
  json_object_set_new(ph, "voltage_peak_V", num(m->voltage_peak_V));
  json_object_set_new(root, "phases", ph);
  json_t *cur = json_object();
  json_object_set_new(cur, "offset_before_A", num(m->current_offset_A[0]));
  json_object_set_new(cur, "offset_after_A", num(m->current_offset_A[1]));
  json_object_set_new(cur, "drift_A_per_s", num(m->current_drift_A_per_s));
  json_object_set_new(cur, "noise_A", num(m->current_noise_A));
  json_object_set_new(cur, "monte_carlo_draws", json_integer(m->mc_draws));
  json_object_set_new(root, "current", cur);
  for (size_t k = 0; k < N_ROWS; ++k)
    json_object_set_new(root, rows[k].key, estimate_json(row_value(m, k)));
  if (s) {
    json_t *cmp = json_object();
    for (size_t k = 0; k < N_ROWS; ++k) {
      double p = predicted(s, rows[k].key);
      if (!isfinite(p)) continue;
      json_t *o = json_object();
      json_object_set_new(o, "measured", num(row_value(m, k)->value));
      json_object_set_new(o, "predicted", num(p));
      json_object_set_new(o, "relative_error", num((row_value(m, k)->value - p) / p));
      json_object_set_new(cmp, rows[k].key, o);
    }
    json_object_set_new(root, "compare", cmp);
  }
  json_object_set_new(root, "notes", json_string(m->notes));
  char *text = json_dumps(root, JSON_INDENT(2) | JSON_REAL_PRECISION(10));
  json_decref(root);
  if (!text) {
    fprintf(stderr, "deapfit: out of memory\n");
    return CLI_EOUTPUT;
  }
  printf("%s\n", text);
  free(text);
  return CLI_OK;
}

/* The simulator on the scene, for --compare. */
static int run_compare(const char *params, const char *scene_path, deap_sim_result *r) {
  deap_material mat;
  deap_scene scene;
  int rc = deap_cli_load_material(params, &mat);
  if (!rc) rc = deap_cli_load_scene(scene_path, &scene);
  if (rc) return rc;
  deap_error err;
  deap_error_clear(&err);
  int srun = deap_simulate(&mat, &scene, NULL, r, &err);
  if (srun != DEAP_OK) {
    cli_print_error(&err);
    return CLI_ESIM;
  }
  return CLI_OK;
}

int cli_measure_main(int argc, char **argv) {
  const char *path = NULL, *params = NULL, *scene = NULL;
  int json = 0;
  deap_measure_options o = deap_measure_default_options();
  for (int i = 1; i < argc; i++) {
    const char *a = argv[i];
    const int more = i + 1 < argc;
    size_t count;
    if (!strcmp(a, "--help") || !strcmp(a, "-h")) {
      measure_usage(stdout);
      return CLI_OK;
    } else if (!strcmp(a, "--json")) json = 1;
    else if (!strcmp(a, "--shunt") && more) {
      if (cli_parse_positive(a, argv[++i], "ohm", &o.shunt_ohm)) return CLI_EUSAGE;
    } else if (!strcmp(a, "--draws") && more) {
      if (cli_parse_size(a, argv[++i], &count) || count > 100000) {
        fprintf(stderr, "deapfit: --draws expects 0 to 100000\n");
        return CLI_EUSAGE;
      }
      o.mc_draws = (int)count;
    } else if (!strcmp(a, "--seed") && more) {
      if (cli_parse_size(a, argv[++i], &count)) return CLI_EUSAGE;
      o.seed = (unsigned long)count;
    } else if (!strcmp(a, "--compare") && i + 2 < argc) {
      params = argv[++i];
      scene = argv[++i];
    } else if (a[0] == '-' && a[1]) {
      fprintf(stderr, "deapfit: measure: unknown option or missing value '%s'\n", a);
      measure_usage(stderr);
      return CLI_EUSAGE;
    } else if (!path) path = a;
    else {
      fprintf(stderr, "deapfit: measure: unexpected argument '%s'\n", a);
      return CLI_EUSAGE;
    }
  }
  if (!path) {
    measure_usage(stderr);
    return CLI_EUSAGE;
  }
  deap_measure_result *m = calloc(1, sizeof *m);
  deap_sim_result *s = params ? calloc(1, sizeof *s) : NULL;
  if (!m || (params && !s)) {
    free(m), free(s);
    fprintf(stderr, "deapfit: out of memory\n");
    return CLI_EINPUT;
  }
  deap_error err;
  deap_error_clear(&err);
  int code = CLI_OK;
  if (deap_measure_read(path, &o, m, &err)) {
    cli_print_error(&err);
    code = CLI_EINPUT;
  }
  if (!code && params) code = run_compare(params, scene, s);
  if (!code) {
    if (json) code = print_json(path, m, s);
    else print_text(path, m, s);
  }
  free(m), free(s);
  return code;
}
