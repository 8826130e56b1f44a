/* The frame's annulus (src/annulus.c) in the FE-consistent Cauchy-stress QLV formulation
 * (model.md section 2, per in-plane direction of the membrane), against independent oracles:
 *  - a homogeneous annulus (outer stretch equal to the electrode's, no voltage) is an
 *    equibiaxial film: its radial and hoop stresses equal deap_qlv_stress(EQUIBIAXIAL, cauchy)
 *    (src/qlv.c, itself tested against closed forms in tests/test_qlv.c and test_slack.c) on
 *    the same stretch history;
 *  - the module's energy balance (edge + electrostatic work = elastic change + branch work)
 *    closes at the trapezoid rule's second order with a folded frozen term (the constant
 *    relaxed Cauchy stress P_off, energy P_off ln l per direction), and the simulator's ledger
 *    closes on Cauchy frame cycles to test_sim_ledger's tolerance;
 *  - the analytic tridiagonal tangent equals central differences of the residual, entry by
 *    entry, both formulations, electrode equation included. */
#include "sim_fixture.h"
#include "annulus.h"
#include "deapfit/sim.h"
#include "sim_result_internal.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#ifndef M_PI
#define M_PI 3.14159265358979323846
#endif

/* Illustrative VHB-like constants (as tests/test_annulus.c: not literature; a stiffening Yeoh
 * law and time scales the short histories below resolve). */
static const double YEOH[3] = {6.3e4, -727, 11.2};
static const double G3[3] = {0.45, 0.2, 0.1}, TAU3[3] = {0.3, 2.0, 15.0};

static deap__annulus_law law_visco(deap_formulation form) {
  deap__annulus_law L = {.C = {YEOH[0], YEOH[1], YEOH[2]}, .s_el = 1 - G3[0] - G3[1] - G3[2],
                         .nk = 3, .form = form};
  for (int k = 0; k < 3; k++) L.g[k] = G3[k], L.tau[k] = TAU3[k];
  return L;
}

static deap_material material(deap_formulation form) {
  deap_material m = {.C10 = YEOH[0], .C20 = YEOH[1], .C30 = YEOH[2], .n_prony = 3,
                     .formulation = form, .slack = DEAP_SLACK_NONE};
  for (int k = 0; k < 3; k++) m.g[k] = G3[k], m.tau[k] = TAU3[k];
  return m;
}

/* The paper's experiment geometry (1 cm^2 electrode at lp = 4 in a 4 cm^2 window) with the
 * relaxed state at stretch0. */
static deap__annulus_geom geom(double stretch0, int n) {
  const double lp = 4, L0 = 0.01 / lp, A = L0 / sqrt(M_PI);
  return (deap__annulus_geom){.A = A, .B = A / sqrt(0.25), .H0 = 63e-6 * lp * lp,
                              .eps = DEAP_EPSILON0 * 4.7, .stretch0 = stretch0,
                              .passive_scale = 1, .n_elements = n};
}

static deap__annulus *make(const deap__annulus_law *L, const deap__annulus_geom *g) {
  deap__annulus *a = NULL;
  deap_error e;
  if (deap__annulus_create(L, g, &a, &e)) fail_msg("create: %s", e.message);
  return a;
}

static double smooth(double u) { return u * u * u * (10 + u * (-15 + 6 * u)); }

/* ---------- (a) the homogeneous annulus is the equibiaxial film ---------- */

enum { HIST_N = 241 };

/* Stretch history from the unstretched film (the relaxed state at 1 is also deap_qlv_stress's
 * start): up to 3 in 2 s, hold 2 s, down to 2 in 2 s, hold 2 s; 30 samples per second. */
static void history(double *t, double *l) {
  for (int i = 0; i < HIST_N; i++) {
    t[i] = i / 30.0;
    const double u = t[i];
    l[i] = u < 2 ? 1 + 2 * smooth(u / 2) : u < 4 ? 3 : u < 6 ? 3 - smooth((u - 4) / 2) : 2;
  }
}

/* Largest deviation of the annulus's stresses (pull on the electrode = radial stress at R = A,
 * the frame's reaction at R = B, the electrode's own law) from the film law, over the history,
 * relative to the film's peak. */
static double homogeneous_error(deap_formulation form, double *peak, double *film_out) {
  double t[HIST_N], l[HIST_N], film[HIST_N];
  history(t, l);
  const deap_material mat = material(form);
  deap_error e;
  if (deap_qlv_stress(&mat, DEAP_MODE_EQUIBIAXIAL, t, l, HIST_N, film, NULL)) fail_msg("film law");
  const deap__annulus_law L = law_visco(form);
  const deap__annulus_geom g = geom(1, 8);
  deap__annulus *a = make(&L, &g);
  double err = 0;
  *peak = 0;
  for (int i = 0; i < HIST_N; i++) *peak = fmax(*peak, fabs(film[i]));
  for (int i = 1; i < HIST_N; i++) {
    if (deap__annulus_step_interface(a, t[i] - t[i - 1], l[i], 0, l[i], &e))
      fail_msg("step %d: %s", i, e.message);
    deap__annulus_out o;
    deap__annulus_get(a, &o);
    const double dev = fmax(fmax(fabs(o.traction_Pa - film[i]), fabs(o.outer_traction_Pa - film[i])),
                            fabs(o.electrode_stress_Pa - film[i]));
    err = fmax(err, dev);
    /* in tension throughout: the smallest in-plane Cauchy stress is l times the film's */
    err = fmax(err, fabs(o.min_passive_stress_Pa - l[i] * film[i]) / l[i]);
  }
  deap__annulus_free(a);
  if (film_out) memcpy(film_out, film, sizeof film);
  return err / *peak;
}

static void test_homogeneous_is_equibiaxial_film(void **state) {
  (void)state;
  double peak_c, peak_n, film_c[HIST_N], film_n[HIST_N];
  const double ec = homogeneous_error(DEAP_FORM_QLV_CAUCHY, &peak_c, film_c);
  const double en = homogeneous_error(DEAP_FORM_QLV_NOMINAL, &peak_n, film_n);
  if (!(ec < 1e-10)) fail_msg("cauchy: annulus vs film law %.3g of the peak", ec);
  if (!(en < 1e-10)) fail_msg("nominal: annulus vs film law %.3g of the peak", en);
  /* the two formulations differ on these ramps by far more than the tolerance */
  double d = 0;
  for (int i = 0; i < HIST_N; i++) d = fmax(d, fabs(film_c[i] - film_n[i]));
  if (!(d > 0.02 * peak_c)) fail_msg("formulations only %.3g of the peak apart", d / peak_c);
  if (getenv("DEAP_TEST_VERBOSE"))
    printf("homogeneous: cauchy %.3g, nominal %.3g of the peak %.4g kPa; formulations %.3g apart\n",
           ec, en, peak_c / 1e3, d / peak_c);
  assert_true(peak_c > 1e5);
}

/* ---------- (c) energy balance and ledger ---------- */

/* The module's energy balance over a viscoelastic cycle with voltage and a moving outer edge,
 * with a folded frozen term (s_el + g_f, P_off = -g_f D(stretch0)) in the chosen formulation. */
static double balance_residual(deap_formulation form, int n, double *scale) {
  deap__annulus_law L = law_visco(form);
  const double lp = 4, gf = 0.1;
  const double pe = deap_yeoh_stress(DEAP_MODE_EQUIBIAXIAL, YEOH, lp, NULL, NULL);
  L.s_el += gf;
  L.g[0] -= gf; /* keep g_inf + sum g = 1 */
  L.P_off = -gf * (form == DEAP_FORM_QLV_CAUCHY ? lp * pe : pe);
  const deap__annulus_geom g = geom(lp, 16);
  deap__annulus *a = make(&L, &g);
  deap__annulus_out o;
  deap__annulus_get(a, &o);
  const double E0 = o.elastic_J, dt = 1.0 / n;
  deap_error e;
  for (int half = 0; half < 2; half++)
    for (int i = 1; i <= n; i++) {
      const double u = half ? 1 - smooth((double)i / n) : smooth((double)i / n);
      if (deap__annulus_step(a, dt, 3500 * u, lp * (1 + 0.1 * u), &e)) fail_msg("step: %s", e.message);
    }
  deap__annulus_get(a, &o);
  deap__annulus_free(a);
  *scale = fmax(fmax(fabs(o.boundary_work_J), fabs(o.es_work_J)), fabs(o.branch_work_J));
  return o.boundary_work_J + o.es_work_J - (o.elastic_J - E0) - o.branch_work_J;
}

static void test_energy_balance_cauchy(void **state) {
  (void)state;
  double s1, s2;
  const double r1 = balance_residual(DEAP_FORM_QLV_CAUCHY, 50, &s1);
  const double r2 = balance_residual(DEAP_FORM_QLV_CAUCHY, 100, &s2);
  if (!(fabs(r2) < 1e-4 * s2)) fail_msg("residual %.3g J vs largest term %.3g J", r2, s2);
  if (!(fabs(r2) < 0.35 * fabs(r1))) fail_msg("residual %.3g -> %.3g J: not second order", r1, r2);
  assert_true(s2 > 1e-6);
  if (getenv("DEAP_TEST_VERBOSE"))
    printf("energy balance: residual %.3g -> %.3g J (50 -> 100 steps) of %.3g J\n", r1, r2, s2);
}

static deap_sim_result simulate(const deap_material *m, const deap_scene *s) {
  deap_sim_options o = deap_sim_default_options();
  o.dynamics = DEAP_DYNAMICS_QUASI_STATIC;
  deap_sim_result r;
  deap_error e;
  if (deap_simulate(m, s, &o, &r, &e)) fail_msg("simulate: %s", e.message);
  return r;
}

/* A Cauchy material on the frame: the cycle runs (no refusal), its ledger closes to 1e-6 of the
 * largest term (test_sim_ledger's tolerance), and it differs from the nominal one. Two scenes:
 * the paper's experiment (electrical actuation, a voltage drop: a snap) and a mechanical one
 * with a slow term folded frozen (P_off). */
static void test_sim_frame_cauchy_ledger(void **state) {
  (void)state;
  char path[1024];
  snprintf(path, sizeof path, "%s/datasets/scenes/paper-experiment-lp4.json", DEAP_SOURCE_DIR);
  deap_scene s[2];
  deap_error e;
  if (deap_scene_read(path, NULL, &s[0], &e)) fail_msg("%s: %s", path, e.message);
  const char *json = "{\"side_at_prestretch_m\": 0.01, \"thickness_at_prestretch_m\": 63e-6, "
                     "\"prestretch\": 4, \"stretch_act\": 1.05, \"voltage_V\": 2000, "
                     "\"boundary\": \"frame\", \"area_ratio\": 0.25, \"frequency_Hz\": 1}";
  if (deap_scene_parse(json, "test", NULL, &s[1], &e)) fail_msg("scene: %s", e.message);
  deap_material c = material(DEAP_FORM_QLV_CAUCHY), n = material(DEAP_FORM_QLV_NOMINAL);
  c.tau[2] = n.tau[2] = 1e9; /* folded frozen: a constant relaxed stress */
  for (int i = 0; i < 2; i++) {
    const deap_sim_result rc = simulate(&c, &s[i]), rn = simulate(&n, &s[i]);
    int frozen = 0;
    for (size_t j = 0; j < rc.n_items; j++) frozen += strcmp(rc.items[j].action, "folded-frozen") == 0;
    assert_int_equal(frozen, 1);
    const double big = largest_ledger_term(&rc);
    if (!(fabs(rc.energy_balance_residual_J) <= 1e-6 * big))
      fail_msg("scene %d: ledger residual %.3g J vs largest term %.3g J", i,
               rc.energy_balance_residual_J, big);
    assert_true(rc.energy_converted_J > 0 && rc.dissipated_J > 0);
    if (!(fabs(rc.energy_converted_J / rn.energy_converted_J - 1) > 1e-3))
      fail_msg("scene %d: cauchy converts %.6g J as nominal %.6g J", i, rc.energy_converted_J,
               rn.energy_converted_J);
    if (getenv("DEAP_TEST_VERBOSE"))
      printf("scene %d: converted %.6g J (nominal %.6g J), Cmin %.6g F (%.6g F), residual %.3g J "
             "of %.3g J\n", i, rc.energy_converted_J, rn.energy_converted_J, rc.capacitance_min_F,
             rn.capacitance_min_F, rc.energy_balance_residual_J, big);
  }
}

/* A frame whose electrode is pulled far out in a small window (lp 1.5, lmax 1.95, r(B) = 2.12 A)
 * compresses the annulus radially next to the electrode: the loss-of-tension limit is crossed
 * and the warning says where (radial, in the innermost of the 32 log-spaced elements: its outer
 * Gauss point, R/A = 1.009) and how much. */
static void test_compressed_annulus_reported(void **state) {
  (void)state;
  const char *json = "{\"side_at_prestretch_m\": 0.01, \"thickness_at_prestretch_m\": 63e-6, "
                     "\"prestretch\": 1.5, \"stretch_act\": 1.3, \"voltage_V\": 500, "
                     "\"boundary\": \"frame\", \"area_ratio\": 0.5}";
  deap_scene s;
  deap_error e;
  if (deap_scene_parse(json, "test", NULL, &s, &e)) fail_msg("scene: %s", e.message);
  const deap_material c = material(DEAP_FORM_QLV_CAUCHY);
  const deap_sim_result r = simulate(&c, &s);
  assert_int_equal(r.first_limit, DEAP_LIMIT_TENSION);
  const char *w = strstr(r.warnings, "the frame's annulus carries compression");
  if (!w) fail_msg("no annulus compression warning in: %s", r.warnings);
  double kPa, Rmm, ratio;
  char dir[16];
  if (sscanf(strstr(w, "down to"), "down to %lf kPa %15s Cauchy stress at reference radius %lf mm "
             "(%lf", &kPa, dir, &Rmm, &ratio) != 4)
    fail_msg("unexpected warning: %s", w);
  assert_true(kPa < -10);
  assert_string_equal(dir, "radial");
  /* a Gauss point of the first element: 1 < R/A < (B/A)^(1/32) */
  if (!(ratio > 1 && ratio < pow(1 / sqrt(0.5), 1.0 / 32)))
    fail_msg("most compressed at R/A = %g, not next to the electrode", ratio);
  TU_ASSERT_REL(Rmm * 1e-3 / ratio, 0.01 / 1.5 / sqrt(M_PI), 1e-3, "the electrode's reference radius");
}

/* ---------- (d) the tangent against central differences ---------- */

enum { TN = 8 };

/* max over entries of |analytic - central difference| / max |column|, for a step of dt from a
 * non-uniform state with history (a voltage ramp with the outer edge moved), at a trial state
 * perturbed off equilibrium. */
static double tangent_error(deap_formulation form) {
  const deap__annulus_law L = law_visco(form);
  const deap__annulus_geom g = geom(4, TN);
  deap__annulus *a = make(&L, &g);
  deap_error e;
  for (int i = 1; i <= 6; i++)
    if (deap__annulus_step(a, 0.1, 600.0 * i, 4 * (1 + 0.01 * i), &e)) fail_msg("step: %s", e.message);
  const double *R, *r0;
  const int n = deap__annulus_nodes(a, &R, &r0);
  assert_int_equal(n, TN + 1);
  double r[TN + 1], f[TN + 1], dg[TN + 1], of[TN], fp[TN + 1], fm[TN + 1], dd[TN + 1], oo[TN];
  for (int i = 0; i < n; i++) r[i] = r0[i] * (1 + 2e-3 * sin(1.0 + i));
  const double dt = 0.05;
  if (deap__annulus_residual(a, dt, 1, r, f, dg, of)) fail_msg("residual outside the domain");
  double worst = 0;
  for (int j = 0; j < n - 1; j++) { /* r_N is imposed */
    double rr[TN + 1];
    memcpy(rr, r, sizeof rr);
    const double h = 1e-6 * r[j];
    rr[j] = r[j] + h;
    if (deap__annulus_residual(a, dt, 1, rr, fp, dd, oo)) fail_msg("residual outside the domain");
    rr[j] = r[j] - h;
    if (deap__annulus_residual(a, dt, 1, rr, fm, dd, oo)) fail_msg("residual outside the domain");
    double col = 0, dev = 0;
    for (int i = 0; i < n; i++) {
      const double fd = (fp[i] - fm[i]) / (2 * h);
      const double an = i == j ? dg[i] : i == j - 1 ? of[i] : i == j + 1 ? of[j] : 0;
      col = fmax(col, fabs(an));
      dev = fmax(dev, fabs(fd - an));
    }
    worst = fmax(worst, dev / col);
  }
  deap__annulus_free(a);
  return worst;
}

static void test_tangent_vs_differences(void **state) {
  (void)state;
  const double ec = tangent_error(DEAP_FORM_QLV_CAUCHY), en = tangent_error(DEAP_FORM_QLV_NOMINAL);
  if (getenv("DEAP_TEST_VERBOSE")) printf("tangent vs differences: cauchy %.3g, nominal %.3g\n", ec, en);
  if (!(ec < 1e-6)) fail_msg("cauchy tangent vs central differences: %.3g", ec);
  if (!(en < 1e-6)) fail_msg("nominal tangent vs central differences: %.3g", en);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_homogeneous_is_equibiaxial_film),
      cmocka_unit_test(test_energy_balance_cauchy),
      cmocka_unit_test(test_sim_frame_cauchy_ledger),
      cmocka_unit_test(test_tangent_vs_differences),
      cmocka_unit_test(test_compressed_annulus_reported),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
