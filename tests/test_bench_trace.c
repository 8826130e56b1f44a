/* Simulated bench traces (deap_trace_from_sim, simulate --trajectory), seeded noise on them
 * (deap_trace_add_noise, synth --trace) and their measurement (deap_measure, measure --compare):
 * the simulated capacitances, energy and leakage come back within the measurement's stated
 * error plus a discretisation bound; --compare places a same-parameter trace inside the
 * prediction's interval and a trace of a stiffer film (C10 doubled) outside; bad trace files
 * are refused with file:line and nothing on stdout. */
#include "sim_fixture.h"
#include "deapfit/measure.h"
#include "sim_result_internal.h"

#include <jansson.h>

#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* The default scene (paper design, lp = 3, 10 Hz, constant voltage) on the test material, a
 * leaky film (Rp = 1 GOhm, G = 1 nS), sampled into smp (at most cap samples). */
static deap_sim_result simulate_leaky(deap_sim_sample *smp, size_t cap, deap_scene *scene) {
  deap_material mat = visco();
  deap_scene_default(scene);
  scene->film_resistance_ohm = 1e9;
  deap_sim_options so = deap_sim_default_options();
  so.buffer = smp;
  so.buffer_len = cap;
  deap_sim_result sim;
  deap_error err;
  int rc = deap_simulate(&mat, scene, &so, &sim, &err);
  if (rc) fail_msg("simulate: %s", err.message);
  assert_true(sim.n_samples < cap);
  return sim;
}

/* Trapezoid integral of the current from row 0 to row j, into q[j]. */
static void charge_integral(const deap_trace *tr, double *q) {
  q[0] = 0;
  for (size_t k = 1; k < tr->n; ++k)
    q[k] = q[k - 1] + 0.5 * (tr->current_A[k] + tr->current_A[k - 1]) *
                          (tr->time_s[k] - tr->time_s[k - 1]);
}

/* The noiseless trace: the current integrates back to the simulated charge. Oracles: over the
 * whole trace, the branch charge (film discharged at the end: the leakage charge int V/Rp dt)
 * exactly; at every row away from a voltage step, (Q(j-1) + 2 Q(j) + Q(j+1)) / 4 of the
 * simulated branch charge (uniform steps: the cell-average construction, src/bench_trace.c). */
static void test_current_integrates_to_charge(void **state) {
  (void)state;
  enum { NS = 2000 };
  deap_sim_sample *smp = calloc(NS, sizeof *smp);
  deap_scene scene;
  deap_sim_result sim = simulate_leaky(smp, NS, &scene);
  deap_trace tr;
  deap_error err;
  if (deap_trace_from_sim(smp, sim.n_samples, &tr, &err)) fail_msg("%s", err.message);
  size_t in_cycle = 0; /* rows of the cycle: the steps' sample pairs merged */
  for (size_t k = 0; k < tr.n; ++k) {
    int quiet = tr.time_s[k] < 0 || tr.time_s[k] > sim.period_s * (1 + 1e-12);
    in_cycle += !quiet;
    if (quiet && !(tr.voltage_V[k] == 0 && tr.current_A[k] == 0))
      fail_msg("row %zu at %.6g s, outside the cycle, not quiet", k, tr.time_s[k]);
  }
  assert_true(in_cycle >= 300 && in_cycle < sim.n_samples && tr.n >= in_cycle + 2 * 100);
  for (size_t k = 1; k < tr.n; ++k) assert_true(tr.time_s[k] > tr.time_s[k - 1]);
  double *q = malloc(tr.n * sizeof *q), qmax = 0, leak = 0;
  charge_integral(&tr, q);
  for (size_t k = 0; k < tr.n; ++k) qmax = fmax(qmax, fabs(tr.branch_charge_C[k]));
  for (size_t k = 1; k < sim.n_samples; ++k) /* the leakage charge, from V/Rp directly */
    leak += 0.5 * (smp[k].voltage_V + smp[k - 1].voltage_V) / 1e9 *
            (smp[k].time_s - smp[k - 1].time_s);
  assert_true(leak > 1e-3 * qmax); /* the leakage is in the trace (not dropped as negligible) */
  TU_ASSERT_REL(q[tr.n - 1], leak, 1e-9, "charge left in the branch = leakage charge");
  TU_ASSERT_REL(tr.branch_charge_C[tr.n - 1], leak, 1e-9, "branch charge at the end");
  size_t checked = 0;
  for (size_t j = 2; j + 2 < tr.n; ++j) {
    int step = 0;
    for (size_t k = j - 2; k <= j + 2; ++k)
      step |= fabs(tr.voltage_V[k] - tr.voltage_V[k - (k > 0)]) > 1;
    if (step) continue;
    const double *b = tr.branch_charge_C;
    double want = 0.25 * (b[j - 1] + 2 * b[j] + b[j + 1]);
    if (!(fabs(q[j] - want) <= 1e-9 * qmax))
      fail_msg("row %zu: integral %.12g C, expected %.12g C", j, q[j], want);
    ++checked;
  }
  assert_true(checked > 250);
  free(q);
  deap_trace_free(&tr);
  free(smp);
}

/* The film charge the measurement sees at each row of the noiseless trace (the current's
 * trapezoid integral less that of the leakage V / Rp, as measure does with G = 1/Rp): into q. */
static void film_charge_seen(const deap_trace *tr, double rp, double *q) {
  charge_integral(tr, q);
  double leak = 0;
  for (size_t k = 1; k < tr->n; ++k) {
    leak += 0.5 * (tr->voltage_V[k] + tr->voltage_V[k - 1]) / rp *
            (tr->time_s[k] - tr->time_s[k - 1]);
    q[k] -= leak;
  }
}

/* The bound on the capacitance measured at row j against the simulated ref (F): the simulated
 * capacitance there against ref (the detected phase boundary lies a few rows inside the
 * simulator's), the noiseless film charge seen at row j against the simulated one there (the
 * trapezoid integral, above), and the measured voltage's error relative to the source's. */
static double cap_bound(const deap_trace *tr, const double *seen, size_t j, double ref,
                        double volt, double v_meas) {
  return fabs(tr->state[j].capacitance_F - ref) + fabs(seen[j] - tr->state[j].charge_C) / volt +
         ref * fabs(v_meas - volt) / volt;
}

static void assert_recovered(const deap_estimate *e, double want, double bound, const char *what) {
  double tol = 3 * e->std_error + bound;
  print_message("%-8s measured %.7g +- %.3g, simulated %.7g, |diff| %.3g <= 3 stderr + bound "
                "%.3g = %.3g\n", what, e->value, e->std_error, want, fabs(e->value - want),
                bound, tol);
  if (!(fabs(e->value - want) <= tol))
    fail_msg("%s: measured %.9g, simulated %.9g: off by %.3g, beyond 3 stderr (%.3g) + the "
             "discretisation bound %.3g", what, e->value, want, fabs(e->value - want),
             e->std_error, bound);
}

/* Noise on the simulated trace (1 uA, 0.5 V; the 2 kV-class charging pulse peaks near 6 mA):
 * measure gets the simulated Cmax, Cmin, energy converted and the 1 nS leakage back within
 * 3 stated standard errors plus the bound above (the film still moves for a few rows after
 * the step on this dynamic run: the detected start sees up to 0.2 % more capacitance than the
 * simulator's Cmax at the step). */
static void test_noisy_trace_recovers_simulation(void **state) {
  (void)state;
  enum { NS = 2000 };
  deap_sim_sample *smp = calloc(NS, sizeof *smp);
  deap_scene scene;
  deap_sim_result sim = simulate_leaky(smp, NS, &scene);
  deap_trace tr;
  deap_error err;
  if (deap_trace_from_sim(smp, sim.n_samples, &tr, &err)) fail_msg("%s", err.message);
  double *seen = malloc(tr.n * sizeof *seen);
  film_charge_seen(&tr, scene.film_resistance_ohm, seen);
  if (deap_trace_add_noise(&tr, 1e-6, 0.5, 5, &err)) fail_msg("%s", err.message);
  deap_measure_options o = deap_measure_default_options();
  deap_measure_result r;
  if (deap_measure_arrays("simulated", tr.n, tr.time_s, tr.voltage_V, tr.current_A, &o, &r,
                          &err))
    fail_msg("%s", err.message);
  const double volt = scene.voltage_V, va = r.voltage_active_V;
  double b_max = cap_bound(&tr, seen, r.active_start, sim.capacitance_max_F, volt, va);
  double b_min = cap_bound(&tr, seen, r.active_end, sim.capacitance_min_F, volt, va);
  double b_e = 0.5 * volt * volt * (b_max + b_min) +
               2 * sim.energy_converted_J * fabs(va - volt) / volt;
  assert_recovered(&r.capacitance_max_F, sim.capacitance_max_F, b_max, "Cmax");
  assert_recovered(&r.capacitance_min_F, sim.capacitance_min_F, b_min, "Cmin");
  assert_recovered(&r.energy_converted_J, sim.energy_converted_J, b_e, "E conv");
  assert_recovered(&r.leakage_conductance_S, 1e-9, 0, "G");
  /* what the test resolves: Cmax to 0.6 %, Cmin and the energy to 2 % */
  assert_true(3 * r.capacitance_max_F.std_error + b_max < 6e-3 * sim.capacitance_max_F);
  assert_true(3 * r.capacitance_min_F.std_error + b_min < 2e-2 * sim.capacitance_min_F);
  assert_true(3 * r.energy_converted_J.std_error + b_e < 2e-2 * sim.energy_converted_J);
  free(seen);
  deap_trace_free(&tr);
  free(smp);
}

/* Bad arguments: too few samples, time going backwards, negative noise. */
static void test_bad_arguments(void **state) {
  (void)state;
  deap_sim_sample s[4] = {{.time_s = 0}, {.time_s = 1}, {.time_s = 0.5}, {.time_s = 2}};
  deap_trace tr;
  deap_error err;
  assert_int_equal(deap_trace_from_sim(s, 2, &tr, &err), DEAP_EINVAL);
  assert_int_equal(deap_trace_from_sim(s, 4, &tr, &err), DEAP_EINVAL);
  assert_non_null(strstr(err.message, "time order"));
  s[2].time_s = 1.5;
  assert_int_equal(deap_trace_from_sim(s, 4, &tr, &err), 0);
  assert_int_equal(deap_trace_add_noise(&tr, -1, 0, 1, &err), DEAP_EINVAL);
  deap_trace_free(&tr);
}

/* Run cmd (a shell command line); its exit status, stdout+stderr into out. */
static int run(char *out, size_t n, const char *fmt, ...) {
  char cmd[4096];
  va_list ap;
  va_start(ap, fmt);
  vsnprintf(cmd, sizeof cmd, fmt, ap);
  va_end(ap);
  return tu_run(cmd, out, n);
}

/* The "compare" block of `measure --json --compare` on trace against the bundled sample fit on
 * the default scene (delta-method interval); caller json_decref()s the root in *root. */
static json_t *compare_block(const char *trace, json_t **root) {
  char so[700], out[8192];
  snprintf(so, sizeof so, "%s.json", trace);
  int rc = run(out, sizeof out, "'%s' measure '%s' --json --draws 50 --uq-samples 0 --compare "
               "'%s/fits/vhb4910-synthetic.json' '%s/datasets/scenes/paper-design-lp3.json' "
               ">'%s'", DEAP_CLI, trace, DEAP_SOURCE_DIR, DEAP_SOURCE_DIR, so);
  if (rc) fail_msg("measure --compare exit %d: %s", rc, out);
  json_error_t je;
  *root = json_load_file(so, 0, &je);
  if (!*root) fail_msg("measure --json output: %s", je.text);
  json_t *cmp = json_object_get(*root, "compare");
  assert_non_null(cmp);
  return cmp;
}

static int inside(json_t *cmp, const char *key) {
  json_t *o = json_object_get(cmp, key), *in = o ? json_object_get(o, "inside") : NULL;
  if (!in || !json_is_boolean(in)) fail_msg("compare.%s.inside missing or not a boolean", key);
  json_t *ci = json_object_get(o, "predicted_ci95");
  assert_true(json_is_array(ci) && json_array_size(ci) == 2);
  return json_is_true(in);
}

/* The prediction intervals of --compare are those `simulate --json --samples 0` reports for the
 * same parameter file and scene (the uncertainty module's own JSON, an independent path). */
static void check_intervals(const char *dir, const char *fit, json_t *cmp) {
  char so[600], out[4096];
  snprintf(so, sizeof so, "%s/sim.json", dir);
  int rc = run(out, sizeof out, "('%s' simulate '%s' '%s/datasets/scenes/paper-design-lp3.json' "
               "--json --samples 0 >'%s')", DEAP_CLI, fit, DEAP_SOURCE_DIR, so);
  if (rc) fail_msg("simulate --json exit %d: %s", rc, out);
  json_error_t je;
  json_t *root = json_load_file(so, 0, &je);
  if (!root) fail_msg("simulate --json: %s", je.text);
  json_t *outs = json_object_get(json_object_get(root, "uncertainty"), "outputs");
  const char *keys[] = {"capacitance_max_F", "capacitance_min_F", "energy_converted_J"};
  for (int k = 0; k < 3; ++k) {
    json_t *want = json_object_get(json_object_get(outs, keys[k]), "ci95");
    json_t *got = json_object_get(json_object_get(cmp, keys[k]), "predicted_ci95");
    if (!want || !got) fail_msg("%s: no ci95 to compare", keys[k]);
    for (size_t e = 0; e < 2; ++e)
      TU_ASSERT_REL(json_number_value(json_array_get(got, e)),
                    json_number_value(json_array_get(want, e)), 1e-8, keys[k]);
  }
  json_decref(root);
}

/* simulate --trajectory | synth --trace (1 uA, 0.5 V) | measure --compare on the sample fit:
 * a trace simulated from the same parameters lies inside the prediction's interval (widened by
 * the measurement's own) for Cmax, Cmin and the energy; a trace of the same film with C10
 * doubled lies outside for Cmin and the energy (the film contracts further), and inside for
 * Cmax (set by the prescribed stretch lmax, the same for both films). */
static void test_cli_simulate_synth_measure_compare(void **state) {
  (void)state;
  char *dir = tu_tempdir(), out[8192], p2[600], raw[600], noisy[600];
  const char *fit = DEAP_SOURCE_DIR "/fits/vhb4910-synthetic.json";
  /* the stiffer film: the sample fit with C10 doubled */
  json_error_t je;
  json_t *pj = json_load_file(fit, 0, &je);
  assert_non_null(pj);
  json_t *c10 = json_object_get(json_object_get(json_object_get(pj, "yeoh"), "C10"), "value");
  assert_non_null(c10);
  json_real_set(c10, 2 * json_real_value(c10));
  snprintf(p2, sizeof p2, "%s/c10x2.json", dir);
  assert_int_equal(json_dump_file(pj, p2, JSON_REAL_PRECISION(17)), 0);
  json_decref(pj);
  const char *params[2] = {fit, p2};
  for (int which = 0; which < 2; ++which) {
    snprintf(raw, sizeof raw, "%s/raw%d.csv", dir, which);
    snprintf(noisy, sizeof noisy, "%s/noisy%d.csv", dir, which);
    int rc = run(out, sizeof out, "'%s' simulate '%s' --no-uncertainty --trajectory '%s' "
                 ">/dev/null", DEAP_CLI, params[which], raw);
    if (rc) fail_msg("simulate exit %d: %s", rc, out);
    rc = run(out, sizeof out, "'%s' synth --trace '%s' --current-noise 1e-6 --voltage-noise "
             "0.5 --seed 3 -o '%s'", DEAP_CLI, raw, noisy);
    if (rc) fail_msg("synth --trace exit %d: %s", rc, out);
    json_t *root;
    json_t *cmp = compare_block(noisy, &root);
    int cmax = inside(cmp, "capacitance_max_F"), cmin = inside(cmp, "capacitance_min_F");
    int e = inside(cmp, "energy_converted_J");
    print_message("%s: inside Cmax %d Cmin %d energy %d\n", which ? "C10 x 2" : "same", cmax,
                  cmin, e);
    assert_true(cmax);
    assert_int_equal(cmin, !which);
    assert_int_equal(e, !which);
    if (!which) check_intervals(dir, fit, cmp);
    json_decref(root);
  }
  /* the text report names the interval and the verdict */
  assert_int_equal(run(out, sizeof out, "'%s' measure '%s' --draws 20 --uq-samples 0 --compare "
                       "'%s' '%s/datasets/scenes/paper-design-lp3.json'", DEAP_CLI, noisy, fit,
                       DEAP_SOURCE_DIR), 0);
  if (!strstr(out, "OUTSIDE") || !strstr(out, "inside") || !strstr(out, "95% interval"))
    fail_msg("%s", out);
  tu_rmtree(dir);
  free(dir);
}

/* A bad trace file made from a simulated one: measure exits 3 naming file:line and what was
 * expected, and prints nothing on stdout (--json included). */
static void expect_bad(const char *dir, const deap_trace *tr, const char *name, long line,
                       const char *needle) {
  char path[600], so[700], out[4096];
  snprintf(path, sizeof path, "%s/%s.csv", dir, name);
  snprintf(so, sizeof so, "%s/%s.stdout", dir, name);
  deap_error err;
  if (deap_trace_write_csv(path, tr, 1, &err)) fail_msg("%s", err.message);
  int rc = run(out, sizeof out, "('%s' measure '%s' --json >'%s')", DEAP_CLI, path, so);
  char where[700];
  if (line > 0) snprintf(where, sizeof where, "%s:%ld", path, line);
  else snprintf(where, sizeof where, "%s:", path);
  const char *at = strstr(out, where);
  if (rc != 3 || !at || !strstr(out, needle))
    fail_msg("%s: exit %d, expected 3 with '%s' and '%s' in: %s", name, rc, where, needle, out);
  print_message("%s: %s", name, out);
  at += strlen(where);
  if (line > 0 ? (*at >= '0' && *at <= '9') : !(*at >= '1' && *at <= '9'))
    fail_msg("%s: expected %s at line %ld in: %s", name, path, line, out);
  char *text = tu_read_file(so);
  assert_non_null(text);
  if (text[0]) fail_msg("%s: stdout not empty: %s", name, text);
  free(text);
}

static void test_cli_bad_traces(void **state) {
  (void)state;
  enum { NS = 2000 };
  deap_sim_sample *smp = calloc(NS, sizeof *smp);
  deap_scene scene;
  deap_sim_result sim = simulate_leaky(smp, NS, &scene);
  deap_trace tr;
  deap_error err;
  if (deap_trace_from_sim(smp, sim.n_samples, &tr, &err)) fail_msg("%s", err.message);
  free(tr.state), free(tr.branch_charge_C); /* the three channels only */
  tr.state = NULL, tr.branch_charge_C = NULL;
  if (deap_trace_add_noise(&tr, 1e-6, 0.5, 9, &err)) fail_msg("%s", err.message);
  size_t n = tr.n;
  double *v0 = malloc(n * sizeof *v0), *i0 = malloc(n * sizeof *i0), t_keep;
  memcpy(v0, tr.voltage_V, n * sizeof *v0), memcpy(i0, tr.current_A, n * sizeof *i0);
  char *dir = tu_tempdir();
  double peak = 0;
  size_t first = n, last = 0;
  for (size_t k = 0; k < n; ++k) peak = fmax(peak, v0[k]);
  for (size_t k = 0; k < n; ++k)
    if (v0[k] > 0.02 * peak) first = first < k ? first : k, last = k;
  /* no active phase: the voltage rises by half while the film is charged, never holds */
  for (size_t k = first; k <= last; ++k)
    tr.voltage_V[k] = v0[k] * (0.5 + 0.5 * (double)(k - first) / (double)(last - first));
  expect_bad(dir, &tr, "no-active-phase", (long)first + 2, "no active phase");
  /* saturated voltage: clipped 1 V below the plateau, from the first row that reaches it */
  const double clip = scene.voltage_V - 1;
  size_t k_clip = 0;
  while (v0[k_clip] < clip) ++k_clip;
  for (size_t k = 0; k < n; ++k) tr.voltage_V[k] = fmin(v0[k], clip);
  expect_bad(dir, &tr, "saturated-voltage", (long)k_clip + 2, "saturated");
  memcpy(tr.voltage_V, v0, n * sizeof *v0);
  /* saturated current: clipped at -20 uA (the active phase returns about -50 uA) */
  for (size_t k = 0; k < n; ++k) tr.current_A[k] = fmax(i0[k], -2e-5);
  expect_bad(dir, &tr, "saturated-current", 0, "saturated");
  /* no signal: the current channel holds its noise only */
  memset(tr.current_A, 0, n * sizeof *i0);
  if (deap_trace_add_noise(&tr, 1e-6, 0, 4, &err)) fail_msg("%s", err.message);
  expect_bad(dir, &tr, "no-signal", (long)first + 2, "no signal");
  memcpy(tr.current_A, i0, n * sizeof *i0);
  /* time going backwards at row n/2 (line n/2 + 2 below the header) */
  t_keep = tr.time_s[n / 2];
  tr.time_s[n / 2] = tr.time_s[n / 2 - 2];
  expect_bad(dir, &tr, "time-backwards", (long)(n / 2) + 2, "strictly increasing");
  tr.time_s[n / 2] = t_keep;
  tu_rmtree(dir);
  free(dir);
  free(v0), free(i0);
  deap_trace_free(&tr);
  free(smp);
}

/* The film capacitance of the simulated trajectory CSV (column 8) at the first row of the
 * plateau (phase 1) at the harvesting voltage v_plateau: the state after the drop's jump. */
static double plateau_start_truth(const char *csv, double v_plateau) {
  /* (%.12g in the file: the truth to 1e-12) */
  FILE *f = fopen(csv, "r");
  assert_non_null(f);
  char line[1024];
  double c = NAN;
  assert_non_null(fgets(line, sizeof line, f)); /* header */
  while (isnan(c) && fgets(line, sizeof line, f)) {
    double t, v, i, st, vel, q, cap;
    int ph;
    if (sscanf(line, "%lf,%lf,%lf,%d,%lf,%lf,%lf,%lf", &t, &v, &i, &ph, &st, &vel, &q, &cap) == 8 &&
        ph == 1 && v == v_plateau)
      c = cap;
  }
  fclose(f);
  return c;
}

/* measured / predicted value of key in measure's JSON (predicted from its compare block, or NAN). */
static double jnum(json_t *root, const char *key, int predicted) {
  json_t *o = predicted ? json_object_get(json_object_get(root, "compare"), key)
                        : json_object_get(root, key);
  if (!o) fail_msg("no '%s' in measure's JSON", key);
  return json_real_value(json_object_get(o, predicted ? "predicted" : "value"));
}

/* One meaning per quantity (issue 23): `simulate --trajectory` on paper-experiment-lp4 (4 kV,
 * then 2 kV while the film contracts) and `measure --compare` on that trace name the same
 * capacitances. Oracles: simulate's Cmax (the capacitance at the end of the 4 kV phase) and
 * Cmin (plateau end) and energy_converted_J from the compare block; the plateau's start from
 * the trajectory's own state column (the film's capacitance after the drop's jump); the step's
 * conversion 1/2 V^2 (Cmax - C_plateau_start) and the plateau's 1/2 V^2 (C_ps - Cmin) from
 * those. Capacitances within 1 %, the energy and the step's within 3 %; the plateau's (a small
 * difference of two capacitances: 0.25 % on C_ps is 2 % of the energy) within 1 % of the
 * energy. */
static void check_lp4(const char *dir, const char *fit, const char *what) {
  char trace[600], js[700], out[8192];
  snprintf(trace, sizeof trace, "%s/lp4-%s.csv", dir, what);
  snprintf(js, sizeof js, "%s.json", trace);
  int rc = run(out, sizeof out, "'%s' simulate '%s' '%s/datasets/scenes/paper-experiment-lp4.json' "
               "--no-uncertainty --trajectory '%s' >/dev/null", DEAP_CLI, fit, DEAP_SOURCE_DIR,
               trace);
  if (rc) fail_msg("simulate exit %d: %s", rc, out);
  rc = run(out, sizeof out, "'%s' measure '%s' --json --draws 20 --no-uncertainty --compare '%s' "
           "'%s/datasets/scenes/paper-experiment-lp4.json' >'%s'", DEAP_CLI, trace, fit,
           DEAP_SOURCE_DIR, js);
  if (rc) fail_msg("measure exit %d: %s", rc, out);
  json_error_t je;
  json_t *root = json_load_file(js, 0, &je);
  if (!root) fail_msg("measure --json output: %s", je.text);
  const double V = 2000.0;
  const double cmax = jnum(root, "capacitance_max_F", 1), cmin = jnum(root, "capacitance_min_F", 1);
  const double e_sim = jnum(root, "energy_converted_J", 1);
  const double cps = plateau_start_truth(trace, V);
  assert_true(isfinite(cps) && cmax > cps);
  /* simulate names the same quantities: its plateau start is the trajectory's state there, its
   * step conversion 1/2 V^2 (Cmax - C_ps) */
  TU_ASSERT_REL(jnum(root, "capacitance_plateau_start_F", 1), cps, 1e-6, "simulate's C_ps");
  TU_ASSERT_REL(jnum(root, "energy_step_J", 1), 0.5 * V * V * (cmax - cps), 1e-6,
                "simulate's step conversion");
  TU_ASSERT_REL(jnum(root, "capacitance_hv_end_F", 1), cmax, 0, "compare's C_hv is Cmax");
  print_message("lp4 %s: C_hv %.5g / %.5g pF, C_ps %.5g / %.5g pF, C_end %.5g / %.5g pF, "
                "E %.5g / %.5g uJ, step %.5g / %.5g uJ, plateau %.4g / %.4g uJ (measured / simulated)\n",
                what, jnum(root, "capacitance_hv_end_F", 0) * 1e12, cmax * 1e12,
                jnum(root, "capacitance_plateau_start_F", 0) * 1e12, cps * 1e12,
                jnum(root, "capacitance_end_F", 0) * 1e12, cmin * 1e12,
                jnum(root, "energy_converted_J", 0) * 1e6, e_sim * 1e6,
                jnum(root, "energy_step_J", 0) * 1e6, 0.5 * V * V * (cmax - cps) * 1e6,
                jnum(root, "energy_plateau_J", 0) * 1e6, 0.5 * V * V * (cps - cmin) * 1e6);
  TU_ASSERT_REL(jnum(root, "capacitance_hv_end_F", 0), cmax, 0.01, "C at the end of 4 kV");
  TU_ASSERT_REL(jnum(root, "capacitance_max_F", 0), cmax, 0.01, "Cmax");
  TU_ASSERT_REL(jnum(root, "capacitance_start_F", 0), cmax, 0.01, "C at active start");
  TU_ASSERT_REL(jnum(root, "capacitance_plateau_start_F", 0), cps, 0.01, "C at plateau start");
  TU_ASSERT_REL(jnum(root, "capacitance_end_F", 0), cmin, 0.01, "C at plateau end");
  TU_ASSERT_REL(jnum(root, "energy_converted_J", 0), e_sim, 0.03, "energy converted");
  TU_ASSERT_REL(jnum(root, "energy_step_J", 0), 0.5 * V * V * (cmax - cps), 0.03,
                "energy in the voltage step");
  const double ep = jnum(root, "energy_plateau_J", 0);
  if (!(fabs(ep - 0.5 * V * V * (cps - cmin)) <= 0.01 * e_sim))
    fail_msg("energy on the plateau %.6g J, simulated %.6g J", ep, 0.5 * V * V * (cps - cmin));
  json_decref(root);
}

static void test_cli_lp4_named_capacitances(void **state) {
  (void)state;
  char *dir = tu_tempdir();
  check_lp4(dir, DEAP_SOURCE_DIR "/fits/vhb4910-synthetic.json", "sample-fit");
  char rel[5][512], args[3000] = "";
  const char *names[5] = {"1d5", "2d0", "3d0", "4d0", "6d0"};
  int have = 1;
  for (int k = 0; k < 5 && have; ++k) {
    char r[64];
    snprintf(r, sizeof r, "vhb4910-zhao/single-step-relaxation/%s.csv", names[k]);
    have = tu_shared_data(r, rel[k], sizeof rel[k]) != NULL;
    if (have) snprintf(args + strlen(args), sizeof args - strlen(args), " --relax '%s'", rel[k]);
  }
  if (have) {
    char fit[600], out[8192];
    snprintf(fit, sizeof fit, "%s/relax5.json", dir);
    int rc = run(out, sizeof out, "'%s' fit --gauge-length 80 --area 22%s --prony-terms 3 "
                 "--no-prediction-error -o '%s' >/dev/null", DEAP_CLI, args, fit);
    if (rc) fail_msg("fit exit %d: %s", rc, out);
    check_lp4(dir, fit, "shared-fit");
  } else
    print_message("shared relaxation files absent: the shared-data fit is not checked\n");
  tu_rmtree(dir);
  free(dir);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_current_integrates_to_charge),
      cmocka_unit_test(test_noisy_trace_recovers_simulation),
      cmocka_unit_test(test_bad_arguments),
      cmocka_unit_test(test_cli_simulate_synth_measure_compare),
      cmocka_unit_test(test_cli_bad_traces),
      cmocka_unit_test(test_cli_lp4_named_capacitances),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
