/* The simulator's energy ledger, fidelity bounds and limits on the shipped scenes and two fits,
 * against conservation of energy and closed forms (issue 9). */
#define _DEFAULT_SOURCE
#include "sim_fixture.h"
#include "deapfit/fit.h"
#include "deapfit/params.h"
#include "deapfit/record.h"
#include "params_internal.h"
#include "sim_result_internal.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* ---------- the ledger, fidelity and limits on the shipped scenes ---------- */

static const char *const shipped[] = {"paper-design-lp3.json", "neo-hookean-pull-in.json",
                                      "paper-experiment-lp4.json"};

/* Material 0: the bundled sample fit; 1: a 3-term fit of the 5 shared relaxation files, made
 * here through the library as `deapfit fit --relax ... --gauge-length 80 --area 22
 * --prony-terms 3` does (0 returned when the shared data are absent). */
static int fit_material(int which, deap_material *out) {
  static deap_material cache[2];
  static int state[2]; /* 0 not tried, 1 ready, -1 unavailable */
  if (state[which]) {
    *out = cache[which];
    return state[which] > 0;
  }
  state[which] = -1;
  deap_params *p = calloc(1, sizeof *p);
  assert_non_null(p);
  deap_error e;
  deap_error_clear(&e);
  if (which == 0) {
    char path[1024];
    snprintf(path, sizeof path, "%s/fits/vhb4910-synthetic.json", DEAP_SOURCE_DIR);
    if (deap_params_read(path, p, &e)) fail_msg("%s: %s", path, e.message);
  } else {
    static const char *const files[] = {"1d5.csv", "2d0.csv", "3d0.csv", "4d0.csv", "6d0.csv"};
    deap_record *rec[5] = {NULL};
    deap_read_options ro = deap_read_default_options();
    ro.kind = DEAP_TEST_RELAXATION;
    ro.gauge_length_m = 80e-3;
    ro.area_m2 = 22e-6;
    for (int i = 0; i < 5; i++) {
      char rel[256], buf[1024];
      snprintf(rel, sizeof rel, "vhb4910-zhao/single-step-relaxation/%s", files[i]);
      const char *path = tu_shared_data(rel, buf, sizeof buf);
      if (!path) {
        for (int j = 0; j < i; j++) deap_record_free(rec[j]);
        free(p);
        return 0;
      }
      if (deap_record_read(path, &ro, &rec[i], &e)) fail_msg("%s: %s", path, e.message);
    }
    deap_fit_options fo = deap_fit_default_options();
    fo.prony_terms = 3;
    fo.max_rows_per_file = 4000; /* the CLI's default with Prony terms */
    const int rc = deap_fit((const deap_record *const *)rec, 5, &fo, p, &e);
    for (int j = 0; j < 5; j++) deap_record_free(rec[j]);
    if (rc) fail_msg("fit of the shared relaxation files: %s", e.message);
    assert_int_equal(p->material.n_prony, 3);
  }
  cache[which] = p->material;
  free(p);
  state[which] = 1;
  *out = cache[which];
  return 1;
}

/* Conservation of energy closes the ledger on every shipped scene, both dynamics, both fits:
 * work in = converted + actuation + dissipated + snap + elastic + kinetic. */
static void test_ledger_closes_every_scene(void **state) {
  (void)state;
  int have = 0;
  for (int which = 0; which < 2; which++) {
    deap_material mat;
    if (!fit_material(which, &mat)) continue;
    have++;
    for (size_t i = 0; i < sizeof shipped / sizeof shipped[0]; i++) {
      deap_scene s;
      read_scene(shipped[i], &s);
      for (int dyn = 0; dyn < 2; dyn++) {
        deap_sim_options o = deap_sim_default_options();
        o.dynamics = dyn ? DEAP_DYNAMICS_DYNAMIC : DEAP_DYNAMICS_QUASI_STATIC;
        deap_sim_result r;
        deap_error e;
        const int rc = deap_simulate(&mat, &s, &o, &r, &e);
        if (rc)
          fail_msg("fit %d, %s, %s: %s", which, shipped[i], dyn ? "dynamic" : "qs", e.message);
        const double big = largest_ledger_term(&r);
        if (!(fabs(r.energy_balance_residual_J) <= 1e-6 * big))
          fail_msg("fit %d, %s, %s: residual %g J against %g J", which, shipped[i],
                   dyn ? "dynamic" : "quasi-static", r.energy_balance_residual_J, big);
        /* harvested is net: converted - actuation - losses */
        TU_ASSERT_REL(r.energy_harvested_J,
                      r.energy_converted_J + r.actuation_energy_J - r.losses_J, 1e-12,
                      "harvested = net");
        if (dyn) assert_true(r.snap_loss_J == 0);
      }
    }
  }
  if (have < 2) fprintf(stderr, "test_ledger_closes_every_scene: shared data absent, the "
                                "3-term fit of the relaxation files skipped\n");
}

/* The reductions each shipped scene runs with (pinned or not) keep the error bound within 10 %
 * of the energy converted, once the dynamic step budget is lifted; with it, a scene whose
 * dynamic run exceeds the budget states its (larger) inertia bound instead. The default scene
 * crosses no limit of the cycle on either fit. */
static void test_fidelity_and_default_scene(void **state) {
  (void)state;
  for (int which = 0; which < 2; which++) {
    deap_material mat;
    if (!fit_material(which, &mat)) continue;
    for (size_t i = 0; i < sizeof shipped / sizeof shipped[0]; i++) {
      deap_scene s;
      read_scene(shipped[i], &s);
      deap_sim_result r;
      deap_error e;
      assert_int_equal(deap_simulate(&mat, &s, NULL, &r, &e), 0);
      if (r.dynamic_steps_refused > 0) {
        assert_string_equal(r.items[0].action, "over-budget");
        assert_true(r.error_bound_J >= r.items[0].bound_J && r.quasi_static);
        if (which == 1 && tu_sanitized()) continue; /* the lifted run: 58000 dynamic steps */
        deap_sim_options o = deap_sim_default_options();
        o.dynamic_step_budget = 0;
        assert_int_equal(deap_simulate(&mat, &s, &o, &r, &e), 0);
        assert_false(r.quasi_static); /* the reduction undone, and said so */
        assert_string_equal(r.items[0].action, "undone");
        if (s.dynamics == DEAP_DYNAMICS_QUASI_STATIC)
          assert_non_null(strstr(r.warnings, "pinned by the scene undone"));
      }
      /* (a cycle that is not an operating point reports no bound: an undamped dynamic answer
       * there carries its difference from the damped cycle, issue 23) */
      if (r.energy_valid && !(r.error_bound_J <= 0.1 * fabs(r.energy_converted_J)))
        fail_msg("fit %d, %s: error bound %g J against %g J converted", which, shipped[i],
                 r.error_bound_J, r.energy_converted_J);
    }
    deap_scene d;
    deap_scene_default(&d);
    deap_sim_result r;
    deap_error e;
    assert_int_equal(deap_simulate(&mat, &d, NULL, &r, &e), 0);
    if (r.first_limit >= 0) fail_msg("fit %d: default scene crosses %s", which,
                                     deap_limit_name(r.first_limit));
    assert_true(r.energy_valid);
    for (int k = 0; k < DEAP_N_LIMITS; k++) assert_true(isnan(r.margin[k]) || r.margin[k] > 0.04);
  }
  /* The experiment scene pins quasi-static. Its film rings at about 780 Hz after the 4 -> 2 kV
   * step, far above what the relaxation fit resolves (fastest term 4 s here): the inertia bound
   * takes the loss tangent from the fit's relaxation slope (issue 23), not from the Prony terms'
   * artefact 1e-4, so the ringing is damped within the phase and the reduction stands, with the
   * damping's source stated and the bound within 10 % of the energy (it was over the dynamic
   * step budget with a bound of 101 % before). The same on the 5-file shared fit. */
  for (int which = 0; which < 2; which++) {
    deap_material fm;
    if (!fit_material(which, &fm)) continue;
    deap_scene se;
    read_scene("paper-experiment-lp4.json", &se);
    deap_sim_result rr;
    deap_error ee;
    assert_int_equal(deap_simulate(&fm, &se, NULL, &rr, &ee), 0);
    print_message("experiment, fit %d: energy %.6g J, bound %.3g J (%.3g %%), inertia %s %.3g J\n",
                  which, rr.energy_converted_J, rr.error_bound_J,
                  100 * rr.error_bound_J / rr.energy_converted_J, rr.items[0].action,
                  rr.items[0].bound_J);
    assert_true(rr.quasi_static);
    assert_string_equal(rr.items[0].name, "inertia");
    assert_string_equal(rr.items[0].action, "dropped");
    assert_true(rr.error_bound_J <= 0.1 * fabs(rr.energy_converted_J));
    assert_non_null(strstr(rr.warnings, "from the fit's relaxation slope"));
    assert_non_null(strstr(rr.warnings, "no loss_factor"));
  }
  deap_material mat;
  assert_true(fit_material(0, &mat));
  deap_scene s;
  read_scene("paper-experiment-lp4.json", &s);
  deap_sim_result r;
  deap_error e;
  deap_sim_options o = deap_sim_default_options();
  o.dynamics = DEAP_DYNAMICS_QUASI_STATIC;
  assert_int_equal(deap_simulate(&mat, &s, &o, &r, &e), 0);
  assert_true(r.quasi_static);
  assert_true(r.snap_loss_J > 0);
  /* the paper's convention, from the result's own capacitances */
  TU_ASSERT_REL(r.energy_paper_convention_J,
                0.5 * (r.capacitance_max_F - cap_oracle(&s, s.prestretch)) * s.voltage_V *
                    s.voltage_V, 1e-12, "paper convention");
  /* holding the 4 kV actuation: the long-term (g_inf) equilibrium, checked against a
   * bisection of the same balance written here */
  assert_true(isfinite(r.long_term_stretch));
  assert_true(r.long_term_time_s == fmax(fmax(mat.tau[0], mat.tau[1]), mat.tau[2]));
  TU_ASSERT_REL(r.long_term_margin[DEAP_LIMIT_RUPTURE],
                1 - r.long_term_stretch * r.long_term_stretch / s.rupture_area_stretch, 1e-12,
                "long-term rupture margin");
  assert_true(r.pull_in_search_max_stretch < 8.0 && r.pull_in_search_max_stretch > 7.99);
}

/* Equilibrium stretch of the free neo-Hookean film under voltage V on the stable branch
 * (below 4^(1/6)): V^2 = (mu H0^2/(e0 er)) (l^-2 - l^-8), by bisection. */
static double nh_equilibrium(double mu, double H0, double er, double V) {
  const double k2 = mu * H0 * H0 / (8.8541878128e-12 * er);
  double a = 1, b = pow(4.0, 1.0 / 6.0);
  for (int i = 0; i < 200; i++) {
    const double c = 0.5 * (a + b);
    if (k2 * (pow(c, -2) - pow(c, -8)) < V * V) a = c;
    else b = c;
  }
  return 0.5 * (a + b);
}

/* The snap of an elastic neo-Hookean film released from its equilibrium at one voltage to the
 * next: the work of the out-of-balance force F_es - F_el between the two equilibria, in closed
 * form 1/2 V^2 (C(l1) - C(l0)) - (W(l1) - W(l0)), W = L0^2 H0 mu/2 (2 l^2 + l^-4 - 3). */
static void test_snap_closed_form(void **state) {
  (void)state;
  deap_scene s;
  read_scene("neo-hookean-pull-in.json", &s);
  const double mu = 5e4;
  const deap_material nh = neo_hookean(mu);
  deap_sim_options o = deap_sim_default_options();
  o.dynamics = DEAP_DYNAMICS_QUASI_STATIC;
  deap_sim_result r;
  deap_error e;
  assert_int_equal(deap_simulate(&nh, &s, &o, &r, &e), 0);
  const double H0 = s.thickness_m, L0 = s.side_m;
  const double la = nh_equilibrium(mu, H0, s.permittivity, s.actuation_voltage_V);
  const double lb = nh_equilibrium(mu, H0, s.permittivity, s.voltage_V);
#define W_NH(l) (L0 * L0 * H0 * 0.5 * mu * (2 * (l) * (l) + pow(l, -4) - 3))
  const double snap1 = 0.5 * s.voltage_V * s.voltage_V * (cap_oracle(&s, lb) - cap_oracle(&s, la)) -
                       (W_NH(lb) - W_NH(la));
  const double snap2 = W_NH(lb) - W_NH(1.0); /* voltage off: back to l = 1 */
#undef W_NH
  assert_true(snap1 > 0 && snap2 > 0);
  TU_ASSERT_REL(r.snap_loss_J, snap1 + snap2, 1e-8, "snap against the closed form");
  /* (1e-8: the load's work also carries the trapezoid error of the conversion while the
   * actuation voltage ramps, 1.5e-4 of it at 64 steps; the residual stays far below) */
  assert_true(fabs(r.energy_balance_residual_J) <= 1e-8 * largest_ledger_term(&r));
  /* the electrical net is what the cycle keeps: all of it is lost to the snaps here */
  TU_ASSERT_REL(r.energy_net_J, r.work_in_J - r.snap_loss_J, 1e-6, "net = work in - snap");
}

/* The long-term check on a neo-Hookean film with one Prony term g: the long-term law is
 * neo-Hookean with mu_inf = (1 - g) mu, so holding the 20 kV actuation ends at the closed-form
 * equilibrium of mu_inf, or, when 20 kV exceeds its pull-in voltage, creeps through pull-in. */
static void test_long_term_neo_hookean(void **state) {
  (void)state;
  deap_scene s;
  read_scene("neo-hookean-pull-in.json", &s);
  const double mu = 5e4;
  deap_material m = neo_hookean(mu);
  m.n_prony = 1;
  m.g[0] = 0.2;
  m.tau[0] = 50;
  deap_sim_options o = deap_sim_default_options();
  o.dynamics = DEAP_DYNAMICS_QUASI_STATIC;
  deap_sim_result r;
  deap_error e;
  assert_int_equal(deap_simulate(&m, &s, &o, &r, &e), 0);
  assert_true(r.long_term_voltage_V == s.actuation_voltage_V);
  TU_ASSERT_REL(r.long_term_stretch,
                nh_equilibrium(0.8 * mu, s.thickness_m, s.permittivity, s.actuation_voltage_V),
                1e-9, "long-term equilibrium of the g_inf law");
  assert_true(r.long_term_time_s == 50);
  assert_int_equal(r.long_term_limit, -1);
  m.g[0] = 0.5; /* mu_inf = mu / 2: pull-in at 0.687 H0 sqrt(mu_inf/(e0 er)) = 16.8 kV < 20 kV */
  assert_int_equal(deap_simulate(&m, &s, &o, &r, &e), 0);
  assert_true(isnan(r.long_term_stretch));
  assert_int_equal(r.long_term_limit, DEAP_LIMIT_PULL_IN);
  assert_non_null(strstr(r.warnings, "creeps to pull-in"));
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_ledger_closes_every_scene),
      cmocka_unit_test(test_fidelity_and_default_scene),
      cmocka_unit_test(test_snap_closed_form),
      cmocka_unit_test(test_long_term_neo_hookean),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
