/* Many cycles (src/sim_cycles.c, deap_simulate_cycles): the periodic steady state against
 * independent oracles.
 *  - A small-strain prescribed sine stretch: the steady-state energy dissipated per cycle equals
 *    the closed form pi E''(w) eps0^2 of the Prony series (linear viscoelasticity, E'' the loss
 *    modulus of the edge) to 1e-6, and the periodic solve needs no more than a few cycles.
 *  - The count of cycles to the steady state: the energies of cycles integrated one by one from
 *    rest settle geometrically with the slowest term's factor exp(-T/tau), they change by less
 *    than the tolerance after the reported count, and the count matches the slowest time
 *    constant's prediction.
 *  - The steady cycle of the periodic solve equals many integrated cycles.
 * And the rest of issue 23's simulator items: the damping a relaxation fit cannot see (a
 * material's loss_factor), the pull-in quantities named apart, the extrapolation note with the
 * cycle, --trajectory-rate quasi-static. */
#include "sim_fixture.h"
#include "deapfit/params.h"
#include "params_internal.h"

#include <jansson.h>
#include <stdlib.h>
#include <string.h>

#ifndef M_PI
#define M_PI 3.14159265358979323846
#endif

/* Closed-form equibiaxial Yeoh nominal stress derivative dPe/dl at l (model.md section 1:
 * Pe = 2 (l - l^-5) W'(I1), I1 = 2 l^2 + l^-4), by the product rule, written out here. */
static double dpe_closed(const double C[3], double l) {
  const double I1 = 2 * l * l + pow(l, -4), x = I1 - 3;
  const double wp = C[0] + 2 * C[1] * x + 3 * C[2] * x * x, wpp = 2 * C[1] + 6 * C[2] * x;
  const double dI1 = 4 * l - 4 * pow(l, -5);
  return 2 * (1 + 5 * pow(l, -6)) * wp + 2 * (l - pow(l, -5)) * wpp * dI1;
}

static deap_scene sine_scene(double lp, double amplitude, double f) {
  deap_scene s;
  deap_scene_init(&s);
  s.side_m = 0.01;
  s.thickness_m = 1e-3;
  s.prestretch = lp;
  s.stretch_act = 1 + 2 * amplitude / lp; /* lmax - lp = 2 amplitude */
  s.voltage_V = 1;
  s.frequency_Hz = f;
  s.boundary = DEAP_BOUNDARY_PRESCRIBED;
  s.waveform = DEAP_WAVEFORM_SINE;
  return s;
}

static void run_cycles(const deap_material *mat, const deap_scene *s, const deap_sim_options *o,
                       const deap_cycles_options *co, deap_sim_result *first,
                       deap_sim_result *last, deap_cycles_summary *sum) {
  deap_error e;
  deap_error_clear(&e);
  const int rc = deap_simulate_cycles(mat, s, o, co, first, last, sum, &e);
  if (rc) fail_msg("deap_simulate_cycles: %s", e.message);
}

/* pi E''(w) eps0^2 for the sine: dissipation per cycle of the Prony branches on the edge. */
static void test_sine_dissipation_closed_form(void **state) {
  (void)state;
  const deap_material mat = {.C10 = 2.5e4, .C20 = -100, .C30 = 2, .n_prony = 2,
                             .g = {0.3, 0.25}, .tau = {0.05, 2.0}};
  const double lp = 1.5, A = 1.5e-4, f = 1.0;
  deap_scene s = sine_scene(lp, A, f);
  deap_sim_options o = deap_sim_default_options();
  o.qs_steps = 4000;
  deap_cycles_options co = deap_cycles_default_options();
  deap_sim_result *first = deap_sim_result_alloc(), *last = deap_sim_result_alloc();
  deap_cycles_summary sum;
  run_cycles(&mat, &s, &o, &co, first, last, &sum);
  assert_int_equal(sum.steady, 1);
  assert_int_equal(sum.method, 0);
  const double C[3] = {mat.C10, mat.C20, mat.C30}, w = 2 * M_PI * f, lm = lp + A;
  double loss = 0;
  for (int k = 0; k < mat.n_prony; k++) {
    const double wt = w * mat.tau[k];
    loss += mat.g[k] * wt / (1 + wt * wt);
  }
  /* edge force per unit stretch L0 H0 dPe/dl, two in-plane directions (work 2 L0 F dl) */
  const double E2 = 2 * s.side_m * s.side_m * s.thickness_m * dpe_closed(C, lm) * loss;
  const double oracle = M_PI * E2 * A * A;
  const double got = last->dissipated_J;
  print_message("sine: dissipated per steady cycle %.10g J, closed form %.10g J, rel %.2e; "
                "first cycle %.10g J; %ld cycles to steady (slowest alone %ld), %d solver cycles\n",
                got, oracle, got / oracle - 1, first->dissipated_J, sum.count, sum.count_slowest,
                sum.iterations);
  assert_true(fabs(got / oracle - 1) < 1e-6);
  /* the map is affine: one Newton step is the closed-form periodic part. The cycle from rest
   * (twice: its ledger and its mean stretch), then two Newton iterations of one cycle and its
   * Jacobian (one cycle per term) */
  assert_true(sum.iterations <= 2 + 2 * (1 + mat.n_prony));
  /* the first cycle from rest is not the steady one */
  assert_true(fabs(first->dissipated_J / oracle - 1) > 1e-3);
  /* periodic: the work in equals the dissipation (elastic energy back where it started) */
  assert_true(fabs(last->work_in_J - last->dissipated_J) < 1e-6 * oracle);
  deap_sim_result_free(first);
  deap_sim_result_free(last);
}

/* Cycles integrated from rest: energies E_j of cycle j (steady = 0 runs j cycles). */
static double energy_of_cycle(const deap_material *mat, const deap_scene *s,
                              const deap_sim_options *o, long j, double *dissipated) {
  deap_cycles_options co = deap_cycles_default_options();
  co.steady = 0;
  co.cycles = j;
  deap_sim_result *first = deap_sim_result_alloc(), *last = deap_sim_result_alloc();
  deap_cycles_summary sum;
  run_cycles(mat, s, o, &co, first, last, &sum);
  assert_int_equal(sum.count, j);
  const double e = last->work_in_J;
  *dissipated = last->dissipated_J;
  deap_sim_result_free(first);
  deap_sim_result_free(last);
  return e;
}

static void test_count_matches_slowest_term(void **state) {
  (void)state;
  /* one slow term (tau 2 s at 1 Hz: exp(-T/tau) = 0.607 per cycle) and one fast (0.05 s:
   * settled in one cycle) */
  const deap_material mat = {.C10 = 2.5e4, .C20 = -100, .C30 = 2, .n_prony = 2,
                             .g = {0.3, 0.25}, .tau = {0.05, 2.0}};
  deap_scene s = sine_scene(1.5, 0.05, 1.0); /* not small strain: the map is still affine */
  deap_sim_options o = deap_sim_default_options();
  o.qs_steps = 64;
  deap_cycles_options co = deap_cycles_default_options();
  deap_sim_result *first = deap_sim_result_alloc(), *last = deap_sim_result_alloc();
  deap_cycles_summary sum;
  run_cycles(&mat, &s, &o, &co, first, last, &sum);
  assert_int_equal(sum.steady, 1);
  const double a = exp(-1.0 / 2.0);
  assert_true(fabs(sum.decay_per_cycle - a) < 1e-15);
  /* the slowest term's prediction: the change of its mode after cycle j is (1 - a) a^(j-1) of
   * its size, so the count is 1 + ln(tol ratio) / ln(a); the fast term adds nothing */
  assert_true(labs(sum.count - sum.count_slowest) <= 1);
  /* integrated one by one: the energy per cycle settles geometrically with ratio a */
  double d0, d1, d2, d3;
  const double e4 = energy_of_cycle(&mat, &s, &o, 4, &d0);
  const double e5 = energy_of_cycle(&mat, &s, &o, 5, &d1);
  const double e6 = energy_of_cycle(&mat, &s, &o, 6, &d2);
  const double ratio = (e6 - e5) / (e5 - e4);
  print_message("count %ld (slowest alone %ld), ratio of successive changes %.6f (a %.6f)\n",
                sum.count, sum.count_slowest, ratio, a);
  assert_true(fabs(ratio - a) < 1e-6);
  /* after the count the energies repeat within the tolerance; before it they did not */
  const double scale = fmax(fabs(last->work_in_J), fabs(last->dissipated_J));
  const double ec = energy_of_cycle(&mat, &s, &o, sum.count, &d2);
  const double ec1 = energy_of_cycle(&mat, &s, &o, sum.count + 1, &d3);
  assert_true(fabs(ec1 - ec) <= co.tol * scale);
  assert_true(fabs(d3 - d2) <= co.tol * scale);
  const double eb = energy_of_cycle(&mat, &s, &o, sum.count - 3, &d2);
  const double eb1 = energy_of_cycle(&mat, &s, &o, sum.count - 2, &d3);
  assert_true(fabs(eb1 - eb) > co.tol * scale || fabs(d3 - d2) > co.tol * scale);
  /* the steady cycle equals many integrated ones (a^60 = 1e-13) */
  const double e60 = energy_of_cycle(&mat, &s, &o, 60, &d2);
  assert_true(fabs(e60 - last->work_in_J) <= 1e-9 * scale);
  assert_true(fabs(d2 - last->dissipated_J) <= 1e-9 * scale);
  (void)d0;
  (void)d1;
  deap_sim_result_free(first);
  deap_sim_result_free(last);
}

/* Under a dead load the drive depends on the state: the periodic solve iterates; its steady
 * cycle must equal the integrated one (tau 1.5 s at 2 Hz: a^100 = 1e-29). */
static void test_dead_load_steady_equals_integrated(void **state) {
  (void)state;
  const deap_material mat = {.C10 = 2.5e4, .C20 = -100, .C30 = 2, .n_prony = 2,
                             .g = {0.2, 0.3}, .tau = {0.02, 1.5}};
  deap_scene s;
  deap_scene_default(&s);
  s.frequency_Hz = 2;
  s.voltage_V *= 0.5;
  deap_sim_options o = deap_sim_default_options();
  o.dynamics = DEAP_DYNAMICS_QUASI_STATIC;
  deap_cycles_options co = deap_cycles_default_options();
  deap_sim_result *first = deap_sim_result_alloc(), *last = deap_sim_result_alloc();
  deap_cycles_summary sum;
  run_cycles(&mat, &s, &o, &co, first, last, &sum);
  assert_int_equal(sum.steady, 1);
  assert_int_equal(sum.method, 0);
  double d;
  const double e100 = energy_of_cycle(&mat, &s, &o, 100, &d);
  const double scale = largest_ledger_term(last);
  print_message("dead load: steady work in %.10g J (integrated 100 cycles %.10g J), harvested "
                "first %.6g steady %.6g J, count %ld (slowest alone %ld), %d solver cycles, mean "
                "stretch %.6g -> %.6g\n", last->work_in_J, e100, first->energy_harvested_J,
                last->energy_harvested_J, sum.count, sum.count_slowest, sum.iterations,
                sum.stretch_mean_first, sum.stretch_mean_last);
  assert_true(fabs(e100 - last->work_in_J) <= 1e-6 * scale);
  assert_true(fabs(d - last->dissipated_J) <= 1e-6 * scale);
  assert_true(sum.iterations < 40);
  deap_sim_result_free(first);
  deap_sim_result_free(last);
}

static void test_bad_options(void **state) {
  (void)state;
  const deap_material mat = visco();
  deap_scene s;
  deap_scene_default(&s);
  deap_sim_result *first = deap_sim_result_alloc(), *last = deap_sim_result_alloc();
  deap_cycles_summary sum;
  deap_error e;
  deap_cycles_options co = deap_cycles_default_options();
  co.tol = 0;
  assert_int_equal(deap_simulate_cycles(&mat, &s, NULL, &co, first, last, &sum, &e), DEAP_EINVAL);
  co = deap_cycles_default_options();
  co.steady = 0;
  co.cycles = 0;
  assert_int_equal(deap_simulate_cycles(&mat, &s, NULL, &co, first, last, &sum, &e), DEAP_EINVAL);
  /* a sine needs a prescribed stretch */
  s.waveform = DEAP_WAVEFORM_SINE;
  assert_int_equal(deap_scene_validate(&s, &e), DEAP_ESCENE);
  assert_string_equal(e.column_name, "stretch_waveform");
  deap_sim_result_free(first);
  deap_sim_result_free(last);
}

/* The CLI: --cycles steady --json carries cycles.first, cycles.steady and cycles.count; a
 * quasi-static default scene on the shipped fit reaches a periodic state by the solve. */
static void test_cli_cycles_json(void **state) {
  (void)state;
  char cmd[2048], *out = malloc(1 << 20);
  assert_non_null(out);
  snprintf(cmd, sizeof cmd, "%s simulate %s/fits/vhb4910-synthetic.json --cycles steady --json "
           "--no-uncertainty --dynamics quasi-static", DEAP_CLI, DEAP_SOURCE_DIR);
  if (tu_run(cmd, out, 1 << 20)) fail_msg("%s: %s", cmd, out);
  json_error_t je;
  json_t *root = json_loads(out, 0, &je);
  if (!root) fail_msg("not JSON: %s", je.text);
  json_t *c = json_object_get(root, "cycles");
  assert_non_null(c);
  assert_true(json_is_true(json_object_get(c, "steady_found")));
  assert_true(json_integer_value(json_object_get(c, "count")) > 1);
  const double ef = json_real_value(json_object_get(json_object_get(c, "first"), "energy_harvested_J"));
  const double es = json_real_value(json_object_get(json_object_get(c, "steady"), "energy_harvested_J"));
  const double top = json_real_value(json_object_get(json_object_get(root, "cycle"), "energy_harvested_J"));
  print_message("default scene, quasi-static: first %.6g J, steady %.6g J, count %lld\n", ef, es,
                (long long)json_integer_value(json_object_get(c, "count")));
  assert_true(ef > 0 && es > 0 && fabs(ef - es) > 1e-3 * ef); /* the film creeps: they differ */
  assert_true(top == es); /* the reported cycle is the steady one */
  json_decref(root);
  /* the text report has the section */
  snprintf(cmd, sizeof cmd, "%s simulate %s/fits/vhb4910-synthetic.json --cycles 3 "
           "--no-uncertainty --dynamics quasi-static", DEAP_CLI, DEAP_SOURCE_DIR);
  if (tu_run(cmd, out, 1 << 20)) fail_msg("%s: %s", cmd, out);
  assert_non_null(strstr(out, "Cycles (integrated one by one):"));
  assert_non_null(strstr(out, "not sought: 3 cycles"));
  free(out);
}

/* Issue 23's smaller items through the CLI: the two pull-in quantities named apart, the
 * extrapolation note with the cycle without the uncertainty, --trajectory-rate quasi-static. */
static size_t count_lines(const char *path) {
  FILE *f = fopen(path, "r");
  size_t n = 0;
  int ch;
  if (!f) return 0;
  while ((ch = fgetc(f)) != EOF) n += ch == '\n';
  fclose(f);
  return n;
}

static void test_cli_small_items(void **state) {
  (void)state;
  char cmd[4096], *out = malloc(1 << 20);
  assert_non_null(out);
  /* the design scene has no pull-in: its margin is the stiffness ratio, which scales as V^2,
   * so as a voltage margin it is 1 - sqrt(1 - m) */
  snprintf(cmd, sizeof cmd, "%s simulate %s/fits/vhb4910-synthetic.json --json --no-uncertainty",
           DEAP_CLI, DEAP_SOURCE_DIR);
  if (tu_run(cmd, out, 1 << 20)) fail_msg("%s: %s", cmd, out);
  json_error_t je;
  json_t *root = json_loads(out, 0, &je);
  if (!root) fail_msg("not JSON: %s", je.text);
  json_t *lim = json_object_get(root, "limits");
  assert_string_equal(json_string_value(json_object_get(lim, "pull_in_margin_kind")),
                      "stiffness-ratio");
  const double m = json_real_value(json_object_get(json_object_get(lim, "margins"), "pull-in"));
  const double vm = json_real_value(json_object_get(lim, "pull_in_voltage_margin"));
  print_message("design scene: pull-in stiffness ratio %.4g, as a voltage margin %.4g\n", m, vm);
  assert_true(fabs(vm - (1 - sqrt(1 - m))) < 1e-12 && vm < m);
  /* the extrapolation note goes with the cycle without the uncertainty block */
  json_t *x = json_object_get(json_object_get(root, "cycle"), "extrapolation");
  assert_non_null(x);
  assert_true(json_is_true(json_object_get(x, "extrapolated")));
  assert_non_null(strstr(json_string_value(json_object_get(x, "note")), "equibiaxially"));
  assert_null(json_object_get(root, "uncertainty"));
  json_decref(root);
  snprintf(cmd, sizeof cmd, "%s simulate %s/fits/vhb4910-synthetic.json --no-uncertainty",
           DEAP_CLI, DEAP_SOURCE_DIR);
  if (tu_run(cmd, out, 1 << 20)) fail_msg("%s: %s", cmd, out);
  assert_non_null(strstr(out, "model range"));
  assert_non_null(strstr(out, "stiffness ratio, scales as V^2; as a voltage margin"));
  /* a pull-in under voltage control: the voltage ratio */
  snprintf(cmd, sizeof cmd, "%s simulate %s/fits/vhb4910-synthetic.json "
           "%s/datasets/scenes/neo-hookean-pull-in.json --json --no-uncertainty --dynamics "
           "quasi-static", DEAP_CLI, DEAP_SOURCE_DIR, DEAP_SOURCE_DIR);
  if (tu_run(cmd, out, 1 << 20)) fail_msg("%s: %s", cmd, out);
  root = json_loads(out, 0, &je);
  if (!root) fail_msg("not JSON: %s", je.text);
  lim = json_object_get(root, "limits");
  const char *kind = json_string_value(json_object_get(lim, "pull_in_margin_kind"));
  print_message("neo-Hookean pull-in scene: %s\n", kind);
  assert_string_equal(kind, "voltage-ratio");
  assert_true(json_real_value(json_object_get(lim, "pull_in_voltage_margin")) ==
              json_real_value(json_object_get(json_object_get(lim, "margins"), "pull-in")));
  json_decref(root);
  /* --trajectory-rate in a quasi-static run: rows at the rate asked (1 s phases) */
  char *dir = tu_tempdir();
  size_t rows[2];
  const double hz[2] = {100, 1000};
  for (int i = 0; i < 2; i++) {
    snprintf(cmd, sizeof cmd, "%s simulate %s/fits/vhb4910-synthetic.json "
             "%s/datasets/scenes/paper-experiment-lp4.json --no-uncertainty --dynamics "
             "quasi-static --trajectory %s/t%d.csv --trajectory-rate %g", DEAP_CLI,
             DEAP_SOURCE_DIR, DEAP_SOURCE_DIR, dir, i, hz[i]);
    if (tu_run(cmd, out, 1 << 20)) fail_msg("%s: %s", cmd, out);
    char p[1200];
    snprintf(p, sizeof p, "%s/t%d.csv", dir, i);
    rows[i] = count_lines(p);
  }
  print_message("trajectory rows at 100 Hz %zu, at 1000 Hz %zu\n", rows[0], rows[1]);
  assert_true(rows[1] >= 3000 && rows[1] > 5 * rows[0]);
  free(dir);
  free(out);
}

/* A material's loss_factor is the stated source of the damping above the relaxation window: on
 * the experiment scene (a 780 Hz ringing after the 4 -> 2 kV step) a loss tangent of 0.4 damps
 * the ringing within the phase, 1e-6 leaves the inertia bound at the size of the energy. The
 * parameter file round-trips it and refuses a value outside (0, 10). */
static void test_loss_factor(void **state) {
  (void)state;
  char path[1024], *dir = tu_tempdir(), out_path[1200];
  snprintf(path, sizeof path, "%s/fits/vhb4910-synthetic.json", DEAP_SOURCE_DIR);
  deap_params *p = calloc(1, sizeof *p);
  assert_non_null(p);
  deap_error e;
  assert_int_equal(deap_params_read(path, p, &e), 0);
  assert_true(p->material.loss_factor == 0); /* not in the shipped file */
  deap_scene s;
  read_scene("paper-experiment-lp4.json", &s);
  deap_sim_options o = deap_sim_default_options();
  o.dynamics = DEAP_DYNAMICS_QUASI_STATIC;
  double bound[2], energy[2];
  const double lf[2] = {0.4, 1e-6};
  for (int i = 0; i < 2; i++) {
    deap_material m = p->material;
    m.loss_factor = lf[i];
    deap_sim_result *r = deap_sim_result_alloc();
    assert_int_equal(deap_simulate(&m, &s, &o, r, &e), 0);
    bound[i] = deap_sim_result_item(r, 0)->bound_J;
    energy[i] = deap_sim_result_value(r, DEAP_SIM_ENERGY_CONVERTED_J);
    assert_string_equal(deap_sim_result_item(r, 0)->name, "inertia");
    assert_non_null(strstr(deap_sim_result_warnings(r), "from the material's loss_factor"));
    deap_sim_result_free(r);
  }
  print_message("experiment: inertia bound %.3g J with loss factor 0.4, %.3g J with 1e-6 "
                "(energy %.3g J)\n", bound[0], bound[1], energy[0]);
  assert_true(bound[0] < 1e-3 * energy[0]);
  assert_true(bound[1] > 0.5 * energy[1]);
  /* the parameter file */
  p->material.loss_factor = 0.35;
  snprintf(out_path, sizeof out_path, "%s/lf.json", dir);
  assert_int_equal(deap_params_write(out_path, p, 0, &e), 0);
  deap_params *q = calloc(1, sizeof *q);
  assert_non_null(q);
  assert_int_equal(deap_params_read(out_path, q, &e), 0);
  assert_true(q->material.loss_factor == 0.35);
  char *text = tu_read_file(out_path);
  assert_non_null(text);
  char *at = strstr(text, "\"loss_factor\": ");
  assert_non_null(at);
  at += strlen("\"loss_factor\": ");
  const size_t num_len = strcspn(at, ",\n}");
  char *bad = malloc(strlen(text) + 8);
  assert_non_null(bad);
  snprintf(bad, strlen(text) + 8, "%.*s-1%s", (int)(at - text), text, at + num_len);
  assert_int_not_equal(deap_params_parse(bad, "lf.json", q, &e), 0);
  free(bad);
  print_message("bad loss factor: %s (%s)\n", e.message, e.column_name);
  assert_string_equal(e.column_name, "model.loss_factor");
  free(text);
  free(q);
  free(p);
  free(dir);
}

/* A dynamic run of voltage steps on a film whose ringing lies beyond the relaxation window is
 * undamped: labelled so, and its bound carries the difference from the same cycle
 * quasi-static (the damped limit), not the ODE tolerance alone. */
static void test_undamped_dynamic_label(void **state) {
  (void)state;
  char path[1024];
  snprintf(path, sizeof path, "%s/fits/vhb4910-synthetic.json", DEAP_SOURCE_DIR);
  deap_params *p = calloc(1, sizeof *p);
  assert_non_null(p);
  deap_error e;
  assert_int_equal(deap_params_read(path, p, &e), 0);
  deap_scene s;
  read_scene("neo-hookean-pull-in.json", &s);
  deap_sim_options o = deap_sim_default_options();
  o.dynamics = DEAP_DYNAMICS_DYNAMIC;
  deap_sim_result *dyn = deap_sim_result_alloc(), *qs = deap_sim_result_alloc();
  assert_int_equal(deap_simulate(&p->material, &s, &o, dyn, &e), 0);
  o.dynamics = DEAP_DYNAMICS_QUASI_STATIC;
  assert_int_equal(deap_simulate(&p->material, &s, &o, qs, &e), 0);
  assert_false(deap_sim_result_quasi_static(dyn));
  assert_non_null(strstr(deap_sim_result_warnings(dyn), "UNDAMPED dynamic answer"));
  const deap_fidelity_item *ring = NULL, *num = NULL;
  for (size_t i = 0; i < deap_sim_result_n_items(dyn); i++) {
    const deap_fidelity_item *it = deap_sim_result_item(dyn, i);
    if (!strcmp(it->name, "undamped-ringing")) ring = it;
    if (!strcmp(it->name, "numerical")) num = it;
  }
  assert_non_null(ring);
  assert_non_null(num);
  const double diff = fabs(deap_sim_result_value(dyn, DEAP_SIM_ENERGY_CONVERTED_J) -
                           deap_sim_result_value(qs, DEAP_SIM_ENERGY_CONVERTED_J));
  print_message("undamped dynamic: ringing item %.4g J, |dynamic - quasi-static| %.4g J, ODE "
                "tolerance item %.3g J\n", ring->bound_J, diff, num->bound_J);
  assert_true(fabs(ring->bound_J - diff) <= 1e-3 * diff);
  assert_true(ring->bound_J > 10 * num->bound_J);
  assert_true(deap_sim_result_value(dyn, DEAP_SIM_ERROR_BOUND_J) >= ring->bound_J);
  deap_sim_result_free(dyn);
  deap_sim_result_free(qs);
  free(p);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_sine_dissipation_closed_form),
      cmocka_unit_test(test_count_matches_slowest_term),
      cmocka_unit_test(test_dead_load_steady_equals_integrated),
      cmocka_unit_test(test_bad_options),
      cmocka_unit_test(test_cli_cycles_json),
      cmocka_unit_test(test_cli_small_items),
      cmocka_unit_test(test_loss_factor),
      cmocka_unit_test(test_undamped_dynamic_label),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
