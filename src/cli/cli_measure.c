/* `deapfit measure TRACE.csv [--shunt OHM] [--json] [--compare PARAMS.json SCENE.json]`:
 * capacitances and converted energy of a bench trace, optionally against the simulator. */
#include "cli.h"
#include "cli_simulate.h"
#include "cli_plot.h"
#include "cli_uq.h"
#include "deapfit/measure.h"
#include "sim_result_internal.h"
#include "uq_result_internal.h"

#include <jansson.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

enum { M_SHUNT = CLI_ID_LOCAL, M_COMPARE, M_DRAWS };

static const cli_opt measure_opts[] = {
    {.type = CLI_OPT_GROUP, .group = cli_opts_help},
    {.type = CLI_OPT_POSITIVE, .id = M_SHUNT, .name = "--shunt", .arg = "OHM", .unit = "ohm",
     .help = "the current channel is the voltage across a shunt of OHM ohm\n(1e-6 to 1e12)"},
    {.type = CLI_OPT_FLAG, .id = CLI_ID_JSON, .name = "--json", .help = "the results as JSON on stdout"},
    {.type = CLI_OPT_INPUT, .id = M_COMPARE, .name = "--compare", .arg = "P.json S.json",
     .flags = CLI_OPT_TWO_VALUES,
     .help = "simulate scene S on parameters P and print both side by side:\n"
             "relative error, the prediction's 95 % interval from the file's\n"
             "covariance (as simulate) and whether the measurement lies inside\n"
             "it, widened in quadrature by the measurement's own 95 % interval"},
    {.type = CLI_OPT_COUNT, .id = CLI_ID_SAMPLES, .name = "--samples", .alias = "--uq-samples",
     .arg = "N", .lo = 0, .hi = 1000000, .def = "1000",
     .help = "Monte Carlo samples of the prediction's interval (1000; 0 = delta\n"
             "method only; as simulate --samples; --uq-samples N is an alias)"},
    {.type = CLI_OPT_FLAG, .id = CLI_ID_NO_UNCERTAINTY, .name = "--no-uncertainty",
     .help = "compare without the prediction's interval (one simulation)"},
    {.type = CLI_OPT_COUNT, .id = M_DRAWS, .name = "--draws", .arg = "N", .lo = 2, .hi = 100000,
     .def = "200", .help = "Monte Carlo draws for the uncertainties (2 to 100000, default\n"
                           "200: the errors are the spread of the draws)"},
    {.type = CLI_OPT_COUNT, .id = CLI_ID_SEED, .name = "--seed", .arg = "N", .lo = 0, .hi = -1,
     .def = "1", .help = "seed of the Monte Carlo noise (default 1)"},
    {.type = CLI_OPT_DIR, .id = CLI_ID_PLOT, .name = "--plot", .arg = "DIR",
     .help = "figures (PNG, SVG) and DIR/index.html: voltage and current\n"
             "against time with the phases found, voltage against charge"},
    {.type = CLI_OPT_FLAG, .id = CLI_ID_FORCE, .name = "--force", .flags = CLI_OPT_FORCE,
     .help = "replace existing figures in DIR"},
    {.type = CLI_OPT_END},
};

const cli_opt_table cli_measure_table = {
    .command = "measure", .help_cmd = "measure", .width = 20, .opts = measure_opts,
    .usage =
        "Usage: deapfit measure TRACE.csv [--shunt OHM] [--json] [--compare PARAMS.json "
        "SCENE.json]\n"
        "  TRACE.csv is a bench trace: 'time [s]', 'voltage [V]' (across the active area) and\n"
        "  'current [uA]' (positive into the film), or 'shunt voltage [mV]' with --shunt.\n",
    .epilogue = "Exit codes: 0 ok, 2 usage, 3 unreadable or unusable trace, 6 simulation failed,\n"
                "10 out of memory.\n"};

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
    ROW(capacitance_hv_end_F, "capacitance at high-voltage end", "pF", 1e12),
    ROW(capacitance_plateau_start_F, "capacitance at plateau start", "pF", 1e12),
    ROW(charge_start_C, "charge at active start", "nC", 1e9),
    ROW(charge_moved_C, "charge moved (active phase)", "nC", 1e9),
    ROW(energy_converted_J, "energy 1/2 dC V^2 (const V)", "uJ", 1e6),
    ROW(energy_step_J, "energy in the voltage step", "uJ", 1e6),
    ROW(energy_plateau_J, "energy on the plateau", "uJ", 1e6),
    ROW(energy_constant_charge_J, "energy 1/2 Q^2 d(1/C) (const Q)", "uJ", 1e6),
    ROW(energy_integrated_J, "energy -int V I dt (net)", "uJ", 1e6),
    ROW(leakage_conductance_S, "leakage conductance", "nS", 1e9),
    ROW(leakage_current_A, "leakage current at V", "nA", 1e9),
};
#define N_ROWS (sizeof rows / sizeof rows[0])

static const deap_estimate *row_value(const deap_measure_result *m, size_t k) {
  return (const deap_estimate *)((const char *)m + rows[k].offset);
}

/* The prediction beside a measured row: value, its 95 % interval (NAN: none) and the verdict. */
typedef struct prediction {
  double value, stderr_, ci95[2]; /* stderr_ and ci95 NAN without an interval */
  double window[2];               /* ci95 widened by the measurement's 1.96 stderr */
  int inside;                     /* 1 inside the window, 0 outside, -1 no interval */
} prediction;

/* The simulator's value of a measured row and the uncertainty output that carries its
 * interval (-1: none); value NAN where the simulator has no counterpart. */
static double predicted(const deap_sim_result *s, const char *key, int *uq_id) {
  *uq_id = -1;
  if (!strcmp(key, "capacitance_max_F")) return *uq_id = DEAP_UQ_CMAX, s->capacitance_max_F;
  if (!strcmp(key, "capacitance_min_F")) return *uq_id = DEAP_UQ_CMIN, s->capacitance_min_F;
  if (!strcmp(key, "capacitance_start_F") || !strcmp(key, "capacitance_hv_end_F"))
    return s->capacitance_max_F;
  if (!strcmp(key, "capacitance_end_F")) return s->capacitance_min_F;
  if (!strcmp(key, "capacitance_plateau_start_F")) return s->capacitance_plateau_start_F;
  if (!strcmp(key, "energy_step_J")) return s->energy_step_J;
  if (!strcmp(key, "energy_plateau_J")) return s->energy_converted_J - s->energy_step_J;
  if (!strcmp(key, "charge_moved_C")) return s->charge_moved_C;
  if (!strcmp(key, "energy_converted_J"))
    return *uq_id = DEAP_UQ_ENERGY_CONVERTED, s->energy_converted_J;
  return NAN;
}

/* The comparison of measured row k with the simulation s and the propagation uq (NULL: no
 * covariance in the parameter file). The window: the prediction's interval, each half-width
 * combined in quadrature with the measurement's 1.96 stderr (both uncertainties independent). */
static prediction compare_row(const deap_measure_result *m, size_t k, const deap_sim_result *s,
                              const deap_uq_result *uq) {
  int id;
  prediction p = {.value = predicted(s, rows[k].key, &id), .stderr_ = NAN, .ci95 = {NAN, NAN},
                  .window = {NAN, NAN}, .inside = -1};
  if (!isfinite(p.value) || !uq || id < 0) return p;
  const deap_uq_output *o = &uq->out[id];
  const int mc = uq->n_samples > 0 && isfinite(o->sd_mc);
  p.stderr_ = mc ? o->sd_mc : o->sd_delta;
  p.ci95[0] = mc ? o->ci95_mc[0] : p.value - 1.959964 * p.stderr_;
  p.ci95[1] = mc ? o->ci95_mc[1] : p.value + 1.959964 * p.stderr_;
  const deap_estimate *e = row_value(m, k);
  const double hm = 1.959964 * e->std_error;
  p.window[0] = p.value - hypot(p.value - p.ci95[0], hm);
  p.window[1] = p.value + hypot(p.ci95[1] - p.value, hm);
  if (isfinite(p.window[0]) && isfinite(p.window[1]))
    p.inside = e->value >= p.window[0] && e->value <= p.window[1];
  return p;
}

/* A trace with a high-voltage phase before the active one (a voltage step into the plateau):
 * without one the step's rows repeat the start's and are left out of the text (not the JSON). */
static int has_step(const deap_measure_result *m) {
  return m->energy_step_J.value != 0 || m->energy_step_J.std_error != 0;
}
static int is_step_row(size_t k) {
  const char *key = rows[k].key;
  return !strcmp(key, "capacitance_hv_end_F") || !strcmp(key, "capacitance_plateau_start_F") ||
         !strcmp(key, "energy_step_J") || !strcmp(key, "energy_plateau_J");
}

static void print_text(const char *path, const deap_measure_result *m, const deap_sim_result *s,
                       const deap_uq_result *uq) {
  printf("trace %s: %zu rows; active phase lines %ld to %ld (%.6g s to %.6g s) at %.6g V "
         "(peak %.6g V)\n", path, m->n, m->active_start_line, m->active_end_line,
         m->active_start_s, m->active_end_s, m->voltage_active_V, m->voltage_peak_V);
  printf("current offset %.4g A before, %.4g A after (drift %.4g A/s); noise %.4g A, voltage "
         "noise %.4g V; uncertainties from %d Monte Carlo draws of that noise\n",
         m->current_offset_A[0], m->current_offset_A[1], m->current_drift_A_per_s,
         m->current_noise_A, m->voltage_noise_V, m->mc_draws);
  if (s)
    printf("  %-33s %14s %10s   %14s %9s   %-27s %s\n", "", "measured", "stderr", "predicted",
           "rel.err", "prediction 95% interval", "measured");
  for (size_t k = 0; k < N_ROWS; ++k) {
    const deap_estimate *e = row_value(m, k);
    double f = rows[k].scale;
    if (!has_step(m) && is_step_row(k)) continue;
    printf("  %-33s %11.5g %s %10.3g", rows[k].label, e->value * f, rows[k].unit,
           e->std_error * f);
    prediction p = s ? compare_row(m, k, s, uq) : (prediction){.value = NAN};
    if (isfinite(p.value))
      printf("   %11.5g %s %+8.2f%%", p.value * f, rows[k].unit, 100 * (e->value - p.value) / p.value);
    if (isfinite(p.value) && p.inside >= 0)
      printf("   [%11.5g, %11.5g]  %s", p.ci95[0] * f, p.ci95[1] * f,
             p.inside ? "inside" : "OUTSIDE");
    else if (isfinite(p.value))
      printf("   %-27s n/a", "none");
    printf("\n");
  }
  if (s) {
    printf("predicted energy is the simulator's energy_converted_J (-int 1/2 V^2 dC over the "
           "active phase). ");
    if (uq)
      printf("Interval: the parameter file's covariance propagated (%s, %d samples); the "
             "measurement is inside when it lies in that interval widened, half-width by "
             "half-width in quadrature, by its own 1.96 stderr.\n",
             uq->n_samples > 0 ? "Monte Carlo" : "delta method", uq->n_samples);
    else
      printf("No interval: --no-uncertainty, or the parameter file carries no covariance or "
             "standard errors.\n");
  }
  if (m->n_cycles > 1) {
    printf("%zu cycles, each measured alone (the values above are cycle 1's):\n", m->n_cycles);
    for (size_t c = 0; c < m->n_cycles; ++c) {
      const deap_measure_cycle *y = &m->cycles[c];
      printf("  cycle %zu, lines %ld to %ld: C start %.5g +- %.3g pF, C end %.5g +- %.3g pF, "
             "energy %.5g +- %.3g uJ, -int V I dt %.5g +- %.3g uJ, leakage %.4g +- %.3g nS\n",
             c + 1, y->first_line, y->last_line, y->capacitance_start_F.value * 1e12,
             y->capacitance_start_F.std_error * 1e12, y->capacitance_end_F.value * 1e12,
             y->capacitance_end_F.std_error * 1e12, y->energy_converted_J.value * 1e6,
             y->energy_converted_J.std_error * 1e6, y->energy_integrated_J.value * 1e6,
             y->energy_integrated_J.std_error * 1e6, y->leakage_conductance_S.value * 1e9,
             y->leakage_conductance_S.std_error * 1e9);
    }
  }
  if (m->notes[0]) printf("notes: %s\n", m->notes);
  if (m->warnings[0]) printf("WARNING: %s\n", m->warnings);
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

static json_t *pair(double a, double b) {
  json_t *x = json_array();
  json_array_append_new(x, num(a));
  json_array_append_new(x, num(b));
  return x;
}

static int print_json(const char *path, const deap_measure_result *m, const deap_sim_result *s,
                      const deap_uq_result *uq) {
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
  json_object_set_new(cur, "voltage_noise_V", num(m->voltage_noise_V));
  json_object_set_new(cur, "monte_carlo_draws", json_integer(m->mc_draws));
  json_object_set_new(root, "current", cur);
  for (size_t k = 0; k < N_ROWS; ++k)
    json_object_set_new(root, rows[k].key, estimate_json(row_value(m, k)));
  if (s) {
    json_t *cmp = json_object();
    for (size_t k = 0; k < N_ROWS; ++k) {
      prediction p = compare_row(m, k, s, uq);
      if (!isfinite(p.value)) continue;
      json_t *o = json_object();
      double v = row_value(m, k)->value;
      json_object_set_new(o, "measured", num(v));
      json_object_set_new(o, "measured_stderr", num(row_value(m, k)->std_error));
      json_object_set_new(o, "predicted", num(p.value));
      json_object_set_new(o, "relative_error", num((v - p.value) / p.value));
      json_object_set_new(o, "predicted_stderr", num(p.stderr_));
      json_object_set_new(o, "predicted_ci95", pair(p.ci95[0], p.ci95[1]));
      json_object_set_new(o, "window_ci95", pair(p.window[0], p.window[1]));
      json_object_set_new(o, "inside", p.inside < 0 ? json_null() : json_boolean(p.inside));
      json_object_set_new(cmp, rows[k].key, o);
    }
    json_object_set_new(cmp, "interval_method",
                        uq ? json_string(uq->n_samples > 0 ? "monte-carlo" : "delta")
                           : json_null());
    json_object_set_new(root, "compare", cmp);
  }
  json_t *cyc = json_array();
  for (size_t c = 0; c < m->n_cycles && m->n_cycles > 1; ++c) {
    const deap_measure_cycle *y = &m->cycles[c];
    json_t *o = json_object();
    json_object_set_new(o, "first_line", json_integer(y->first_line));
    json_object_set_new(o, "last_line", json_integer(y->last_line));
    json_object_set_new(o, "capacitance_start_F", estimate_json(&y->capacitance_start_F));
    json_object_set_new(o, "capacitance_end_F", estimate_json(&y->capacitance_end_F));
    json_object_set_new(o, "energy_converted_J", estimate_json(&y->energy_converted_J));
    json_object_set_new(o, "energy_integrated_J", estimate_json(&y->energy_integrated_J));
    json_object_set_new(o, "leakage_conductance_S", estimate_json(&y->leakage_conductance_S));
    json_array_append_new(cyc, o);
  }
  json_object_set_new(root, "cycles", cyc);
  json_object_set_new(root, "notes", json_string(m->notes));
  json_object_set_new(root, "warnings", json_string(m->warnings));
  char *text = json_dumps(root, JSON_INDENT(2) | JSON_REAL_PRECISION(10));
  json_decref(root);
  if (!text) return cli_out_of_memory();
  printf("%s\n", text);
  free(text);
  return CLI_OK;
}

/* The simulator on the scene, for --compare; with the prediction's interval (*uq_out set)
 * when the parameter file carries a covariance or standard errors and uq_samples >= 0. */
static int run_compare(const char *params, const char *scene_path, int uq_samples,
                       deap_sim_result *r, deap_uq_result **uq_out) {
  deap_scene scene;
  int rc = deap_cli_load_scene(scene_path, &scene);
  if (rc) return rc;
  deap_error err;
  deap_error_clear(&err);
  deap_param_dist *d = malloc(sizeof *d);
  deap_uq_result *uq = malloc(sizeof *uq);
  if (!d || !uq) {
    free(d), free(uq);
    return cli_out_of_memory();
  }
  if (deap_uq_dist_read(params, d, &err)) {
    cli_print_error(&err);
    free(d), free(uq);
    return CLI_EINPUT;
  }
  int any = 0;
  for (size_t i = 0; i < d->n; i++) any |= d->covariance[i * DEAP_UQ_MAX_P + i] > 0;
  if (any && uq_samples >= 0) {
    deap_uq_options uo = deap_uq_default_options();
    uo.n_samples = uq_samples;
    rc = cli_uq_run(NULL, &scene, &uo, d, uq);
    if (!rc) *r = uq->centre, *uq_out = uq;
  } else {
    int srun = deap_simulate(&d->material, &scene, NULL, r, &err);
    if (srun != DEAP_OK && srun != DEAP_EUNSTABLE) {
      cli_print_error(&err);
      rc = CLI_ESIM;
    }
  }
  if (!*uq_out) free(uq);
  free(d);
  return rc;
}

typedef struct measure_args {
  const char *path, *params, *scene, *plot_dir;
  int json, force, uq_samples; /* uq_samples -1: --no-uncertainty */
  deap_measure_options o;
} measure_args;

static int measure_opt(void *ctx, const cli_opt *o, const cli_opt_value *v) {
  measure_args *a = ctx;
  if (!o) {
    if (a->path)
      return cli_opt_error(&cli_measure_table, "unexpected argument '%s' (see deapfit help measure)",
                           v->text);
    a->path = v->text;
    return 0;
  }
  switch (o->id) {
  case CLI_ID_JSON: a->json = 1; break;
  case CLI_ID_FORCE: a->force = 1; break;
  case CLI_ID_PLOT: a->plot_dir = v->text; break;
  case M_SHUNT:
    if (v->number < 1e-6 || v->number > 1e12)
      return cli_opt_bad(&cli_measure_table, o, v->text, "a shunt of 1e-6 to 1e12 ohm");
    a->o.shunt_ohm = v->number;
    break;
  case M_DRAWS: a->o.mc_draws = (int)v->count; break;
  case CLI_ID_SEED: a->o.seed = (unsigned long)v->count; break;
  case CLI_ID_SAMPLES:
    if (v->count == 1)
      return cli_opt_bad(&cli_measure_table, o, v->text,
                         "0 (delta method only) or 2 to 1000000 Monte Carlo samples");
    a->uq_samples = (int)v->count;
    break;
  case CLI_ID_NO_UNCERTAINTY: a->uq_samples = -1; break;
  case M_COMPARE:
    a->params = v->text;
    a->scene = v->text2;
    break;
  default: break;
  }
  return 0;
}

int cli_measure_main(int argc, char **argv) {
  measure_args a = {.uq_samples = deap_uq_default_options().n_samples,
                    .o = deap_measure_default_options()};
  const int prc = cli_opt_parse(&cli_measure_table, argc, argv, measure_opt, &a);
  if (prc) return prc == CLI_OPT_HELP_SHOWN ? CLI_OK : prc;
  if (!a.path) return cli_opt_error(&cli_measure_table, "give TRACE.csv (see deapfit help measure)");
  const char *path = a.path, *params = a.params, *scene = a.scene, *plot_dir = a.plot_dir;
  const int json = a.json, force = a.force, uq_samples = a.uq_samples;
  deap_measure_options o = a.o;
  deap_measure_result *m = calloc(1, sizeof *m);
  deap_sim_result *s = params ? calloc(1, sizeof *s) : NULL;
  if (!m || (params && !s)) {
    free(m), free(s);
    return cli_out_of_memory();
  }
  deap_error err;
  deap_error_clear(&err);
  int code = CLI_OK;
  if (deap_measure_read(path, &o, m, &err)) {
    cli_print_error(&err);
    code = CLI_EINPUT;
  }
  deap_uq_result *uq = NULL;
  if (!code && params) code = run_compare(params, scene, uq_samples, s, &uq);
  if (!code) {
    if (json) code = print_json(path, m, s, uq);
    else print_text(path, m, s, uq);
  }
  if (!code && plot_dir) {
    cli_plot *pl = cli_plot_open(plot_dir, force, "deapfit measure: bench trace");
    if (pl) cli_plot_note(pl, "trace %s: Cmax %.5g pF, Cmin %.5g pF, energy 1/2 (C_start - C_end) V^2 "
                          "%.5g uJ at %.5g V", path, m->capacitance_max_F.value * 1e12,
                          m->capacitance_min_F.value * 1e12, m->energy_converted_J.value * 1e6,
                          m->voltage_active_V);
    cli_plot_measure(pl, path, &o, m);
    code = cli_plot_close(pl);
  }
  free(m), free(s), free(uq);
  return code;
}
