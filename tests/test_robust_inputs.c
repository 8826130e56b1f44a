/* Issue 24, second robustness pass: what the readers and the output checks used to take silently.
 * Covariances ("covariance", "covariance_bootstrap") refused with the key and a reason when they
 * are not a covariance of the set's parameters (wrong size, unknown or repeated names, not finite,
 * a negative variance, asymmetric, not positive semi-definite), and the command exiting 3 (bad
 * input) before any work. Oracles: matrices built by hand whose defect is known (an eigenvalue
 * -21 of [[1, 22], [22, 1]] in correlation), and the project's own fit read back. */
#define _DEFAULT_SOURCE
#include "cli_fixture.h"
#include "deapfit/fe_export.h"
#include "deapfit/io.h"
#include "deapfit/params.h"
#include "deapfit/sim.h"
#include "deapfit/uncertainty.h"
#include "params_internal.h" /* has_covariance is what these tests check */

#include <time.h>

#define FIT_FILE DEAP_SOURCE_DIR "/fits/vhb4910-synthetic.json"

/* A parameter file with one Prony term and the given "covariance" member (a JSON fragment). */
static char *with_cov(const char *cov) {
  char *t = malloc(8192);
  assert_non_null(t);
  snprintf(t, 8192,
           "{\"schema\": \"deapfit.params/1\",\n"
           " \"yeoh\": {\"C10\": {\"value\": 35000}, \"C20\": {\"value\": -200}, \"C30\": {\"value\": 5}},\n"
           " \"prony\": {\"terms\": [{\"g\": {\"value\": 0.4}, \"tau\": {\"value\": 2}}]},\n"
           " \"covariance\": %s}\n", cov);
  return t;
}

/* Parse text; the status, the message into msg and has_covariance into *has. */
static int parse_cov(const char *cov, char *msg, size_t n, int *has) {
  char *t = with_cov(cov);
  deap_params *p = malloc(sizeof *p);
  assert_non_null(p);
  deap_error e;
  deap_error_clear(&e);
  const int rc = deap_params_parse(t, "p.json", p, &e);
  snprintf(msg, n, "%s", e.message);
  *has = p->has_covariance;
  free(p);
  free(t);
  return rc;
}

#define EXPECT_COV_REFUSED(cov, needle)                                                        \
  do {                                                                                         \
    char m_[1024];                                                                             \
    int has_;                                                                                  \
    const int rc_ = parse_cov((cov), m_, sizeof m_, &has_);                                    \
    if (rc_ == 0) fail_msg("accepted: %s", (cov));                                             \
    if (!strstr(m_, (needle))) fail_msg("message '%s' lacks '%s'", m_, (needle));              \
    if (!strstr(m_, "covariance")) fail_msg("message '%s' does not name the key", m_);         \
  } while (0)

#define NAMES3 "\"names\": [\"C10\", \"g_1\", \"tau_1\"]"

static void test_covariance_checked_when_read(void **state) {
  (void)state;
  char m[1024];
  int has = 0;
  /* a valid one: diagonal variances with a correlation of 0.5 between C10 and g_1 */
  assert_int_equal(parse_cov("{" NAMES3 ", \"matrix\": [[100, 5e-3, 0], [5e-3, 1e-6, 0], [0, 0, 0.01]]}",
                             m, sizeof m, &has), 0);
  assert_true(has);
  /* none ([] is what the writer puts for a fit without one; all null an undefined one) */
  assert_int_equal(parse_cov("{" NAMES3 ", \"matrix\": []}", m, sizeof m, &has), 0);
  assert_false(has);
  assert_int_equal(parse_cov("{" NAMES3 ", \"matrix\": [[null, null, null], [null, null, null], "
                             "[null, null, null]]}", m, sizeof m, &has), 0);
  assert_false(has);
  /* size: 2 x 2 for 3 names, 4 x 4, a ragged row, a string, a short name list */
  EXPECT_COV_REFUSED("{" NAMES3 ", \"matrix\": [[1, 0], [0, 1]]}", "must be 3 x 3");
  EXPECT_COV_REFUSED("{" NAMES3 ", \"matrix\": [[1,0,0,0],[0,1,0,0],[0,0,1,0],[0,0,0,1]]}", "must be 3 x 3");
  EXPECT_COV_REFUSED("{" NAMES3 ", \"matrix\": [[1, 0, 0], [0, 1], [0, 0, 1]]}", "row 1 is not 3");
  EXPECT_COV_REFUSED("{" NAMES3 ", \"matrix\": \"identity\"}", "must be 3 x 3");
  EXPECT_COV_REFUSED("{\"names\": [\"C10\", \"g_1\"], \"matrix\": [[1, 0, 0], [0, 1, 0], [0, 0, 1]]}",
                     "must be 2 x 2");
  EXPECT_COV_REFUSED("\"a string\"", "must be an object");
  /* names: unknown, a Prony term the set does not have, repeated */
  EXPECT_COV_REFUSED("{\"names\": [\"C99\", \"g_1\", \"tau_1\"], \"matrix\": [[1,0,0],[0,1,0],[0,0,1]]}",
                     "\"C99\": not a parameter");
  EXPECT_COV_REFUSED("{\"names\": [\"C10\", \"g_2\", \"tau_1\"], \"matrix\": [[1,0,0],[0,1,0],[0,0,1]]}",
                     "\"g_2\": not a parameter");
  EXPECT_COV_REFUSED("{\"names\": [\"C10\", \"g_1\", \"C10\"], \"matrix\": [[1,0,0],[0,1,0],[0,0,1]]}",
                     "\"C10\" twice");
  /* values: not finite (one null), a negative variance, asymmetric, not positive semi-definite */
  EXPECT_COV_REFUSED("{" NAMES3 ", \"matrix\": [[1, 0, 0], [0, null, 0], [0, 0, 1]]}", "not a finite number");
  EXPECT_COV_REFUSED("{" NAMES3 ", \"matrix\": [[-354, 0, 0], [0, 1, 0], [0, 0, 1]]}",
                     "variance of C10 is -354");
  EXPECT_COV_REFUSED("{" NAMES3 ", \"matrix\": [[1, 0.5, 0], [0.2, 1, 0], [0, 0, 1]]}", "not symmetric");
  EXPECT_COV_REFUSED("{" NAMES3 ", \"matrix\": [[1, 22, 0], [22, 1, 0], [0, 0, 1]]}",
                     "eigenvalue -21");
  EXPECT_COV_REFUSED("{" NAMES3 ", \"matrix\": [[0, 1e-3, 0], [1e-3, 1, 0], [0, 0, 1]]}",
                     "C10 has variance 0 but covariance");
  /* within the tolerance: a correlation of exactly 1 (singular, PSD) is a covariance */
  assert_int_equal(parse_cov("{" NAMES3 ", \"matrix\": [[4, 2e-3, 0], [2e-3, 1e-6, 0], [0, 0, 1]]}",
                             m, sizeof m, &has), 0);
  /* the project's own fit reads back with its covariance */
  deap_params *p = malloc(sizeof *p);
  deap_error e;
  assert_int_equal(deap_params_read(FIT_FILE, p, &e), 0);
  assert_true(p->has_covariance);
  free(p);
}

/* The fit file with its covariance_bootstrap matrix changed by edit (row i, column k, value),
 * or its names cut to n_names, written to dir/name. */
static char *edited_fit(const cli_env *env, const char *name, int drop_last_row, int i, int k,
                        double value) {
  json_error_t je;
  json_t *root = json_load_file(FIT_FILE, 0, &je);
  assert_non_null(root);
  json_t *m = json_object_get(json_object_get(root, "covariance_bootstrap"), "covariance");
  assert_true(json_is_array(m));
  if (drop_last_row) json_array_remove(m, json_array_size(m) - 1);
  if (i >= 0) json_array_set_new(json_array_get(m, (size_t)i), (size_t)k, json_real(value));
  char *path = path_in(env, name);
  assert_int_equal(json_dump_file(root, path, JSON_INDENT(1)), 0);
  json_decref(root);
  return path;
}

static void test_bootstrap_covariance_checked_exit_3(void **state) {
  cli_env *env = *state;
  struct {
    const char *name;
    int drop, i, k;
    double v;
    const char *needle;
  } cases[] = {
      {"short.json", 1, -1, 0, 0, "must name the set's 9"},
      {"negvar.json", 0, 0, 0, -354, "variance of C10 is -354"},
      {"asym.json", 0, 0, 1, 1e9, "not symmetric"},
  };
  for (size_t c = 0; c < sizeof cases / sizeof *cases; c++) {
    char *path = edited_fit(env, cases[c].name, cases[c].drop, cases[c].i, cases[c].k, cases[c].v);
    deap_param_dist *d = malloc(sizeof *d);
    deap_error e;
    deap_error_clear(&e);
    if (deap_uq_dist_read(path, d, &e) == 0) fail_msg("%s accepted", cases[c].name);
    EXPECT_SUBSTR(e.message, cases[c].needle, cases[c].name);
    EXPECT_SUBSTR(e.message, "covariance_bootstrap", cases[c].name);
    free(d);
    cli_result r = cli(env, "simulate %s --samples 4", cases[c].name);
    EXPECT_RC(r, 3, cases[c].name);
    EXPECT_SUBSTR(r.err, cases[c].needle, cases[c].name);
    if (r.out[0]) fail_msg("%s: a report was printed before the refusal: %.200s", cases[c].name, r.out);
    cli_free(&r);
    free(path);
  }
  /* non positive semi-definite: C10 and C20 correlated beyond 1 */
  json_error_t je;
  json_t *root = json_load_file(FIT_FILE, 0, &je);
  json_t *m = json_object_get(json_object_get(root, "covariance_bootstrap"), "covariance");
  const double v0 = json_number_value(json_array_get(json_array_get(m, 0), 0));
  const double v1 = json_number_value(json_array_get(json_array_get(m, 1), 1));
  json_array_set_new(json_array_get(m, 0), 1, json_real(3 * sqrt(v0 * v1)));
  json_array_set_new(json_array_get(m, 1), 0, json_real(3 * sqrt(v0 * v1)));
  char *path = path_in(env, "npd.json");
  assert_int_equal(json_dump_file(root, path, JSON_INDENT(1)), 0);
  json_decref(root);
  cli_result r = cli(env, "simulate npd.json --samples 4");
  EXPECT_RC(r, 3, "non-PSD bootstrap covariance");
  EXPECT_SUBSTR(r.err, "not positive semi-definite", "non-PSD bootstrap covariance");
  cli_free(&r);
  free(path);
}


/* The fit's distribution with every covariance entry scaled by factor. */
static deap_param_dist *scaled_dist(double factor) {
  deap_param_dist *d = malloc(sizeof *d);
  assert_non_null(d);
  deap_error e;
  assert_int_equal(deap_uq_dist_read(FIT_FILE, d, &e), 0);
  for (size_t i = 0; i < d->n * DEAP_UQ_MAX_P; i++) d->covariance[i] *= factor;
  return d;
}

/* Variances x 1e20 (issue 24: 12 of 50 samples, an interval from the survivors, minutes of
 * integration): every Monte Carlo interval is withheld (fewer than 90 % of the samples), the run
 * stops once that is certain, and it does so in seconds, the same for 1 and 2 threads. */
static void test_mc_interval_needs_its_share_of_samples(void **state) {
  (void)state;
  deap_param_dist *d = scaled_dist(1e20);
  deap_scene scene;
  deap_scene_default(&scene);
  char *json[2] = {NULL, NULL};
  for (int t = 0; t < 2; t++) {
    deap_uq_result *r = deap_uq_result_alloc();
    deap_uq_options o = deap_uq_default_options();
    o.n_samples = 200;
    o.threads = t + 1;
    deap_error e;
    const time_t t0 = time(NULL);
    alarm(240);
    assert_int_equal(deap_uq_propagate(d, &scene, &o, r, &e), 0);
    alarm(0);
    if (time(NULL) - t0 > 120) fail_msg("took %ld s", (long)(time(NULL) - t0));
    const deap_uq_output *en = deap_uq_result_output(r, DEAP_UQ_ENERGY_HARVESTED);
    assert_true(en->too_few_samples);
    assert_true(isnan(en->ci95_mc[0]) && isnan(en->ci95_mc[1]) && isnan(en->sd_mc));
    assert_true(isfinite(en->value)); /* the centre itself is fine */
    /* stopped at the first failure past 10 % of 200: 21, whatever the order the threads ran */
    assert_int_equal(deap_uq_result_n_failed(r), 21);
    assert_true(deap_uq_result_stopped_early(r));
    assert_int_equal(en->n_valid, 0); /* not counted: which samples ran depends on the threads */
    json[t] = deap_uq_result_to_json(d, r);
    assert_non_null(json[t]);
    EXPECT_SUBSTR(json[t], "\"too_few_samples\": true", "JSON");
    EXPECT_SUBSTR(json[t], "\"stopped_early\": true", "JSON");
    deap_uq_result_free(r);
  }
  assert_string_equal(json[0], json[1]);
  free(json[0]);
  free(json[1]);
  /* the unscaled covariance: every sample simulates, the intervals are given */
  free(d);
  d = scaled_dist(1);
  deap_uq_result *r = deap_uq_result_alloc();
  deap_uq_options o = deap_uq_default_options();
  o.n_samples = 40;
  deap_error e;
  assert_int_equal(deap_uq_propagate(d, &scene, &o, r, &e), 0);
  const deap_uq_output *en = deap_uq_result_output(r, DEAP_UQ_ENERGY_HARVESTED);
  assert_false(en->too_few_samples);
  assert_true(en->ci95_mc[0] < en->value && en->value < en->ci95_mc[1]);
  assert_int_equal(deap_uq_result_n_failed(r), 0);
  assert_false(deap_uq_result_stopped_early(r));
  deap_uq_result_free(r);
  free(d);
}

/* The per-run step budget: a dynamic cycle given fewer ODE steps than it needs fails with
 * DEAP_ENOCONV naming the option, and the same budget on the propagation's samples (and
 * differences) withholds every interval and counts the samples over budget. */
static void test_step_budget_per_sample(void **state) {
  (void)state;
  deap_params *p = deap_params_alloc();
  deap_error e;
  assert_int_equal(deap_params_read(FIT_FILE, p, &e), 0);
  deap_scene scene;
  deap_scene_default(&scene);
  deap_sim_options so = deap_sim_default_options();
  so.dynamics = DEAP_DYNAMICS_DYNAMIC;
  so.max_steps = 50;
  deap_sim_result *r = deap_sim_result_alloc();
  assert_int_equal(deap_simulate(deap_params_material(p), &scene, &so, r, &e), DEAP_ENOCONV);
  EXPECT_SUBSTR(e.message, "limit of 50 ODE steps (option max_steps)", "budget message");
  so.max_steps = 0;
  assert_int_equal(deap_simulate(deap_params_material(p), &scene, &so, r, &e), 0);
  deap_sim_result_free(r);
  deap_params_free(p);
  /* 10 steps per sample: nothing but the centre simulates */
  deap_param_dist *d = scaled_dist(1);
  deap_uq_result *u = deap_uq_result_alloc();
  deap_uq_options o = deap_uq_default_options();
  o.n_samples = 10;
  o.sample_max_steps = 10;
  assert_int_equal(deap_uq_propagate(d, &scene, &o, u, &e), 0);
  const deap_uq_output *en = deap_uq_result_output(u, DEAP_UQ_ENERGY_CONVERTED);
  assert_true(isnan(en->sd_delta)); /* the differences ran over budget too */
  assert_true(en->too_few_samples);
  /* 10 samples: the second failure is past 10 %, so the run stops there */
  assert_int_equal(deap_uq_result_n_failed(u), 2);
  deap_uq_result_free(u);
  free(d);
}


/* An output that is one of the inputs (issue 24: `fit --tensile F -o F --force` replaced the data
 * file with JSON): refused whatever --force says, by name, through a hard link and a symbolic
 * link; the input keeps its bytes; a distinct output is still written. */
static void test_output_never_replaces_an_input(void **state) {
  cli_env *env = *state;
  char *src = tu_read_file(SAMPLE_DIR "/tensile.csv");
  assert_non_null(src);
  char *data = path_in(env, "data.csv"), *hard = path_in(env, "hard.csv"), *sym = path_in(env, "sym.csv");
  spit(data, src);
  assert_int_equal(link(data, hard), 0);
  assert_int_equal(symlink("data.csv", sym), 0);
  const char *cmds[] = {"fit --tensile data.csv -o data.csv --force",
                        "data.csv -o data.csv --force",
                        "fit --tensile data.csv -o hard.csv --force",
                        "fit --tensile sym.csv -o ./data.csv --force",
                        "fit -o data.csv --tensile data.csv --force"};
  for (size_t i = 0; i < sizeof cmds / sizeof *cmds; i++) {
    cli_result r = cli(env, "%s", cmds[i]);
    EXPECT_RC(r, 5, cmds[i]);
    EXPECT_SUBSTR(r.err, "is also an input of this command", cmds[i]);
    cli_free(&r);
    char *now = tu_read_file(data);
    if (!now || strcmp(now, src)) fail_msg("%s: the input changed", cmds[i]);
    free(now);
  }
  /* the library call: the same file through another name; a missing or non-file input skipped */
  const char *inputs[] = {"no-such-file", sym, hard};
  deap_error e;
  assert_int_equal(deap_output_check_inputs(data, 1, inputs, 3, &e), DEAP_EEXIST);
  assert_int_equal(deap_output_check_inputs(data, 1, inputs, 1, &e), 0);
  cli_result r = cli(env, "fit --tensile data.csv -o out.json --force");
  EXPECT_RC(r, 0, "a distinct output");
  cli_free(&r);
  free(data);
  free(hard);
  free(sym);
  free(src);
}


/* export (issue 24): C10 = 5e-324 wrote D1 = inf, bulk_ratio 1e308 wrote D1 = 0 under "nearly
 * incompressible", sum g = 1 was exported though Abaqus and Ansys need sum g < 1. Each refused
 * naming the cause; the ordinary material (C10 35 kPa, g 0.4 + 0.3) exports, with D1 = 2 / (1000
 * * 2 C10) = 2.857142857e-08 1/Pa as the oracle. */
static void test_export_refuses_unusable_numbers(void **state) {
  (void)state;
  deap_material m;
  memset(&m, 0, sizeof m);
  m.C10 = 35000;
  m.C20 = -200;
  m.C30 = 5;
  m.n_prony = 2;
  m.g[0] = 0.4;
  m.tau[0] = 1;
  m.g[1] = 0.3;
  m.tau[1] = 30;
  deap_fe_options o = deap_fe_default_options();
  char *text = NULL;
  deap_error e;
  assert_int_equal(deap_fe_export(&m, &o, &text, &e), 0);
  EXPECT_SUBSTR(text, "2.85714285714e-08", "D1 of the ordinary material");
  free(text);
  text = NULL;
  deap_material tiny = m;
  tiny.C10 = 5e-324;
  assert_int_equal(deap_fe_export(&tiny, &o, &text, &e), DEAP_EINVAL);
  EXPECT_SUBSTR(e.message, "D1 = 2/K0", "C10 5e-324");
  assert_null(text);
  deap_fe_options huge = o;
  huge.bulk_ratio = 1e308;
  assert_int_equal(deap_fe_export(&m, &huge, &text, &e), DEAP_EINVAL);
  EXPECT_SUBSTR(e.message, "option bulk_ratio", "bulk_ratio 1e308");
  deap_material full = m;
  full.g[1] = 0.6; /* sum g = 1, g_inf = 0 */
  assert_int_equal(deap_fe_export(&full, &o, &text, &e), DEAP_EINVAL);
  EXPECT_SUBSTR(e.message, "need the sum below 1", "sum g = 1");
  deap_fe_options ansys = o;
  ansys.format = DEAP_FE_ANSYS;
  assert_int_equal(deap_fe_export(&full, &ansys, &text, &e), DEAP_EINVAL);
  full.g[1] = 0.6 - 1e-6; /* g_inf 1e-6: a stiff-enough remainder exports */
  assert_int_equal(deap_fe_export(&full, &o, &text, &e), 0);
  free(text);
}


/* The shipped design scene with top-level key set to value (JSON text): replaced where the file
 * sets it, else added. */
static int scene_with(const char *key, const char *value, deap_scene *s, deap_error *e) {
  char *base = tu_read_file(DEAP_SOURCE_DIR "/datasets/scenes/paper-design-lp3.json");
  assert_non_null(base);
  char pat[128];
  snprintf(pat, sizeof pat, "\n  \"%s\": ", key ? key : "");
  const size_t n = strlen(base) + 256;
  char *text = malloc(n);
  assert_non_null(text);
  char *at = key ? strstr(base, pat) : NULL;
  if (at) {
    const char *rest = at + strlen(pat);
    rest += strcspn(rest, ",\n");
    snprintf(text, n, "%.*s%s%s%s", (int)(at - base), base, pat, value, rest);
  } else {
    char *end = strrchr(base, '}');
    assert_non_null(end);
    *end = '\0';
    if (key) snprintf(text, n, "%s, \"%s\": %s}", base, key, value);
    else snprintf(text, n, "%s}", base);
  }
  deap_scene_options so = deap_scene_default_options();
  const int rc = deap_scene_parse(text, "scene.json", &so, s, e);
  free(text);
  free(base);
  return rc;
}

/* Scene values where the model stops (issue 24): refused when read (permittivity 1e30 reached the
 * ODE as "explicit failed"; thickness 1e-300 m gave Cmax 4.9e299 pF; prestretch 0 read "side ...
 * (got inf)"), or when the cycle shows it: a ledger that does not close to its stated bound
 * (1e9 Hz: 8.1 uJ residual on 2.2e-15 J converted; phases of 1e-12 s; a side of 1e6 m) is an
 * error, and a first-order series loss above 10 % of the energy (Re 1e15 ohm: "losses 129614 J"
 * on 3.57 mJ) refuses the scene. The shipped scene itself closes its ledger. */
static void test_scene_ranges_and_ledger(void **state) {
  (void)state;
  struct {
    const char *key, *value, *needle;
  } read_refused[] = {
      {"permittivity", "1e30", "at most 1e4"},
      {"thickness_m", "1e-300", "at least 1e-7 m"},
      {"thickness_m", "0.5", "at most the side"},
  };
  deap_scene s;
  deap_error e;
  for (size_t i = 0; i < sizeof read_refused / sizeof *read_refused; i++) {
    deap_error_clear(&e);
    if (scene_with(read_refused[i].key, read_refused[i].value, &s, &e) != DEAP_ESCENE)
      fail_msg("%s %s accepted", read_refused[i].key, read_refused[i].value);
    EXPECT_SUBSTR(e.message, read_refused[i].needle, read_refused[i].key);
  }
  /* prestretch 0 with the side given at pre-stretch: the pre-stretch named, not "inf" */
  char *text = strdup("{\"schema\": \"deapfit.scene/1\", \"prestretch\": 0, \"side_at_prestretch_m\": "
                      "0.01, \"thickness_m\": 0.001, \"stretch_act\": 1.9, \"voltage_V\": 4000}");
  deap_scene_options so = deap_scene_default_options();
  assert_int_equal(deap_scene_parse(text, "lp0.json", &so, &s, &e), DEAP_ESCENE);
  EXPECT_SUBSTR(e.message, "pre-stretch must be >= 1 (got 0)", "prestretch 0");
  free(text);

  deap_params *p = deap_params_alloc();
  assert_int_equal(deap_params_read(FIT_FILE, p, &e), 0);
  const deap_material *mat = deap_params_material(p);
  deap_sim_result *r = deap_sim_result_alloc();
  deap_sim_options o = deap_sim_default_options();
  struct {
    const char *key, *value;
    int code;
    const char *needle;
  } run_refused[] = {
      {"frequency_Hz", "1e9", DEAP_ESOLVER, "the energy ledger does not close"},
      {"frequency_Hz", "3.3333e11", DEAP_ESOLVER, "the energy ledger does not close"},
      {"side_at_prestretch_m", "1e6", DEAP_ESOLVER, "the energy ledger does not close"},
      {"series_resistance_ohm", "1e15", DEAP_ESCENE, "more than 10 % of the"},
  };
  for (size_t i = 0; i < sizeof run_refused / sizeof *run_refused; i++) {
    if (scene_with(run_refused[i].key, run_refused[i].value, &s, &e))
      fail_msg("%s: %s", run_refused[i].key, e.message);
    deap_error_clear(&e);
    const int rc = deap_simulate(mat, &s, &o, r, &e);
    if (rc != run_refused[i].code)
      fail_msg("%s %s: status %d (%s)", run_refused[i].key, run_refused[i].value, rc, e.message);
    EXPECT_SUBSTR(e.message, run_refused[i].needle, run_refused[i].key);
  }
  /* the shipped scene and a modest series resistance: the ledger closes, the loss is small */
  assert_int_equal(scene_with(NULL, NULL, &s, &e), 0);
  assert_int_equal(deap_simulate(mat, &s, &o, r, &e), 0);
  assert_int_equal(scene_with("series_resistance_ohm", "1e3", &s, &e), 0);
  assert_int_equal(deap_simulate(mat, &s, &o, r, &e), 0);
  const double loss = deap_sim_result_value(r, DEAP_SIM_SERIES_LOSS_J);
  const double conv = deap_sim_result_value(r, DEAP_SIM_ENERGY_CONVERTED_J);
  if (!(loss > 0 && loss <= DEAP_SIM_SERIES_LOSS_MAX * conv))
    fail_msg("series loss %g J on %g J converted", loss, conv);
  deap_sim_result_free(r);
  deap_params_free(p);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_covariance_checked_when_read),
      cmocka_unit_test_setup_teardown(test_bootstrap_covariance_checked_exit_3, setup, teardown),
      cmocka_unit_test(test_mc_interval_needs_its_share_of_samples),
      cmocka_unit_test(test_step_budget_per_sample),
      cmocka_unit_test_setup_teardown(test_output_never_replaces_an_input, setup, teardown),
      cmocka_unit_test(test_export_refuses_unusable_numbers),
      cmocka_unit_test(test_scene_ranges_and_ledger),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
