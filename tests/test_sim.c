/* The generator cycle simulator against independent oracles: closed-form pull-in of a neo-Hookean
 * membrane, the constant-voltage and constant-charge energy formulas, the energy balance of a
 * closed viscoelastic dynamic cycle, the quasi-static limit of the dynamic cycle, the paper's
 * rupture and capacitance checks, reduced vs full fidelity on every shipped scene, scene errors. */
#define _DEFAULT_SOURCE
#include "testutil.h"
#include "deapfit/params.h"
#include "deapfit/sim.h"
#include "params_internal.h"
#include "sim_result_internal.h"

#include <dirent.h>
#include <jansson.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "sim_fixture.h"

/* ---------- pull-in ---------- */

static void test_pull_in_neo_hookean(void **state) {
  (void)state;
  deap_scene s;
  read_scene("neo-hookean-pull-in.json", &s);
  const double mu = 5e4;
  const deap_material nh = neo_hookean(mu);
  double lc, Vc;
  deap_error e;
  assert_int_equal(deap_pull_in(&nh, &s, &lc, &Vc, &e), 0);
  /* V(l)^2 = (mu H0^2 / (e0 er)) (l^-2 - l^-8): maximum where 2 l^-3 = 8 l^-9, l^6 = 4;
   * V_c = H0 sqrt(mu/(e0 er)) sqrt(4^(-1/3) - 4^(-4/3)) = H0 sqrt(mu/(e0 er)) sqrt(3/4 4^(-1/3)). */
  const double lc_exact = pow(4.0, 1.0 / 6.0);
  const double k = sqrt(0.75 * pow(4.0, -1.0 / 3.0));
  const double Vc_exact = k * s.thickness_m * sqrt(mu / (8.8541878128e-12 * s.permittivity));
  TU_ASSERT_REL(lc, lc_exact, 1e-6, "pull-in stretch 4^(1/6)");
  TU_ASSERT_REL(Vc, Vc_exact, 1e-6, "pull-in voltage");
  assert_true(fabs(k - 0.687) < 5e-4); /* the 0.687, to its digits */
  /* The scene's 20 kV actuation stays below pull-in; the simulated cycle reports the same
   * pull-in point and completes. */
  deap_sim_result r;
  assert_int_equal(deap_simulate(&nh, &s, NULL, &r, &e), 0);
  assert_true(r.completed);
  TU_ASSERT_REL(r.pull_in_stretch, lc_exact, 1e-6, "result pull-in stretch");
  TU_ASSERT_REL(r.pull_in_voltage_V, Vc_exact, 1e-6, "result pull-in voltage");
  assert_true(r.margin[DEAP_LIMIT_PULL_IN] > 0);
  /* Quasi-statically the pull-in margin is the voltage margin 1 - V/V_c of the actuation at
   * 20 kV (0.16 of V_c, not the stiffness ratio 0.71). */
  {
    deap_sim_options qo = deap_sim_default_options();
    qo.dynamics = DEAP_DYNAMICS_QUASI_STATIC;
    assert_int_equal(deap_simulate(&nh, &s, &qo, &r, &e), 0);
    TU_ASSERT_REL(r.margin[DEAP_LIMIT_PULL_IN], 1 - s.actuation_voltage_V / Vc_exact, 1e-9,
                  "pull-in margin as a voltage ratio");
  }
  /* Actuating above V_c: no equilibrium, the simulation names the instability. */
  s.actuation_voltage_V = 1.02 * Vc_exact;
  assert_int_equal(deap_simulate(&nh, &s, NULL, &r, &e), DEAP_EUNSTABLE);
  assert_int_equal(r.first_limit, DEAP_LIMIT_PULL_IN);
}

/* ---------- energy formulas ---------- */

static deap_scene prescribed_scene(deap_cycle_kind cycle) {
  deap_scene s;
  deap_scene_init(&s);
  s.side_m = 0.005;
  s.thickness_m = 5e-4;
  s.prestretch = 2.0;
  s.stretch_act = 1.5;
  s.voltage_V = 2000;
  s.cycle = cycle;
  s.boundary = DEAP_BOUNDARY_PRESCRIBED;
  return s;
}

static void test_energy_constant_voltage(void **state) {
  (void)state;
  deap_scene s = prescribed_scene(DEAP_CYCLE_CONSTANT_VOLTAGE);
  const double Cmax = cap_oracle(&s, 3.0), Cmin = cap_oracle(&s, 2.0);
  const double E = 0.5 * (Cmax - Cmin) * s.voltage_V * s.voltage_V;
  const deap_material mats[2] = {elastic(), visco()};
  for (int i = 0; i < 2; i++) {
    deap_sim_result r;
    deap_error e;
    deap_sim_options o = deap_sim_default_options();
    o.dynamics = DEAP_DYNAMICS_QUASI_STATIC;
    assert_int_equal(deap_simulate(&mats[i], &s, &o, &r, &e), 0);
    TU_ASSERT_REL(r.energy_converted_J, E, 1e-9, "1/2 (Cmax - Cmin) V^2");
    TU_ASSERT_REL(r.energy_harvested_J, E, 1e-9, "no losses");
    TU_ASSERT_REL(r.capacitance_max_F, Cmax, 1e-12, "Cmax");
    TU_ASSERT_REL(r.capacitance_min_F, Cmin, 1e-12, "Cmin");
    TU_ASSERT_REL(r.charge_moved_C, (Cmax - Cmin) * s.voltage_V, 1e-12, "charge moved");
    /* dynamic: the conversion integral is an ODE quadrature */
    o.dynamics = DEAP_DYNAMICS_DYNAMIC;
    o.rtol = 1e-11;
    assert_int_equal(deap_simulate(&mats[i], &s, &o, &r, &e), 0);
    TU_ASSERT_REL(r.energy_converted_J, E, 1e-8, "dynamic 1/2 (Cmax - Cmin) V^2");
  }
}

static void test_energy_constant_charge(void **state) {
  (void)state;
  deap_scene s = prescribed_scene(DEAP_CYCLE_CONSTANT_CHARGE);
  s.voltage_V = 500; /* the voltage rises by Cmax/Cmin = 5.06 while the film contracts */
  const double Cmax = cap_oracle(&s, 3.0), Cmin = cap_oracle(&s, 2.0);
  const double Q = Cmax * s.voltage_V;
  const double E = 0.5 * Q * Q * (1 / Cmin - 1 / Cmax);
  const deap_material m = visco();
  deap_sim_result r;
  deap_error e;
  deap_sim_options o = deap_sim_default_options();
  o.dynamics = DEAP_DYNAMICS_QUASI_STATIC;
  assert_int_equal(deap_simulate(&m, &s, &o, &r, &e), 0);
  TU_ASSERT_REL(r.energy_converted_J, E, 1e-9, "1/2 Q^2 (1/Cmin - 1/Cmax)");
  TU_ASSERT_REL(r.voltage_max_V, Q / Cmin, 1e-9, "V = Q / Cmin at lmin");
  assert_true(r.energy_converted_J > 0); /* the paper's eq. 2 would give a negative number */
  TU_ASSERT_REL(r.charge_moved_C, Q, 1e-12, "charge moved");
}

/* ---------- energy balance of a closed viscoelastic dynamic cycle ---------- */

static void test_energy_balance_dynamic(void **state) {
  (void)state;
  deap_scene s;
  deap_scene_default(&s);
  s.resistivity_ohm_m = 5e11; /* illustrative: Rp C = 20 s, leakage visible */
  s.series_resistance_ohm = 1e5;
  const deap_material m = visco();
  const char *integ[2] = {"explicit", "implicit"};
  for (int i = 0; i < 2; i++) {
    deap_sim_options o = deap_sim_default_options();
    o.full = 1;
    o.integrator = integ[i];
    o.rtol = 1e-10;
    deap_sim_result r;
    deap_error e;
    assert_int_equal(deap_simulate(&m, &s, &o, &r, &e), 0);
    assert_false(r.quasi_static);
    assert_true(r.leakage_loss_J > 0 && r.series_loss_J > 0 && r.dissipated_J > 0);
    /* closed: back at lp at rest */
    assert_true(fabs(r.elastic_change_J) <= 1e-12 * r.work_in_J);
    assert_true(fabs(r.kinetic_change_J) <= 1e-12 * r.work_in_J);
    const double out = r.energy_harvested_J + r.losses_J + r.dissipated_J;
    if (!(fabs(r.work_in_J - out) <= 1e-6 * r.work_in_J))
      fail_msg("%s: work in %.12g != harvested %.6g + losses %.6g + dissipated %.6g (diff %.3g)",
               integ[i], r.work_in_J, r.energy_harvested_J, r.losses_J, r.dissipated_J,
               r.work_in_J - out);
  }
}

/* ---------- quasi-static limit, tiny mass ---------- */

static void test_dynamic_tends_to_quasi_static(void **state) {
  (void)state;
  deap_scene s;
  deap_scene_default(&s);
  s.frequency_Hz = 0.01;
  const deap_material m = visco();
  deap_sim_options o = deap_sim_default_options();
  o.full = 1;
  o.dynamics = DEAP_DYNAMICS_QUASI_STATIC;
  o.qs_steps = 2000;
  deap_sim_result qs, dyn;
  deap_error e;
  deap_sim_options oq = o;
  oq.full = 0;
  assert_int_equal(deap_simulate(&m, &s, &oq, &qs, &e), 0);
  assert_true(qs.quasi_static);
  o.dynamics = DEAP_DYNAMICS_DYNAMIC;
  o.integrator = "implicit";
  assert_int_equal(deap_simulate(&m, &s, &o, &dyn, &e), 0);
  assert_false(dyn.quasi_static);
  TU_ASSERT_REL(dyn.energy_converted_J, qs.energy_converted_J, 1e-3, "0.01 Hz dynamic vs QS");
  TU_ASSERT_REL(dyn.work_in_J, qs.work_in_J, 1e-3, "work in");
}

static void test_tiny_mass_implicit(void **state) {
  (void)state;
  deap_scene s;
  deap_scene_default(&s);
  s.mass_kg = 1e-9;
  s.dynamics = DEAP_DYNAMICS_DYNAMIC;
  const deap_material m = visco();
  deap_sim_options o = deap_sim_default_options();
  o.integrator = "implicit";
  deap_sim_result r, q;
  deap_error e;
  assert_int_equal(deap_simulate(&m, &s, &o, &r, &e), 0);
  assert_true(r.completed);
  assert_false(r.quasi_static);
  assert_string_equal(r.integrator, "implicit");
  o.dynamics = DEAP_DYNAMICS_QUASI_STATIC;
  s.dynamics = DEAP_DYNAMICS_QUASI_STATIC;
  o.qs_steps = 1000;
  assert_int_equal(deap_simulate(&m, &s, &o, &q, &e), 0);
  TU_ASSERT_REL(r.energy_converted_J, q.energy_converted_J, 1e-3, "1e-9 kg vs quasi-static");
}

/* ---------- the paper's checks ---------- */

static void test_paper_rupture_lp4(void **state) {
  (void)state;
  deap_scene s;
  deap_scene_default(&s);
  s.prestretch = 4;
  s.stretch_act = 1.5; /* l^2 = 36: on the rupture limit */
  s.voltage_V = 1000;
  s.boundary = DEAP_BOUNDARY_PRESCRIBED;
  const deap_material m = elastic();
  deap_sim_result r;
  deap_error e;
  assert_int_equal(deap_simulate(&m, &s, NULL, &r, &e), 0);
  assert_true(fabs(r.margin[DEAP_LIMIT_RUPTURE]) < 1e-12);
  assert_int_equal(r.first_limit, -1);
  assert_true(r.energy_valid);
  s.stretch_act = 1.5 * (1 + 1e-6);
  assert_int_equal(deap_simulate(&m, &s, NULL, &r, &e), 0);
  assert_int_equal(r.first_limit, DEAP_LIMIT_RUPTURE);
  /* issue 13 #11: a cycle that crosses a limit is not an operating point, so its energy is not
   * reported as a precise one */
  assert_false(r.energy_valid);
  /* the pre-stretch sweep stretches each lp to the rupture limit: lact = 6 / lp */
  deap_sweep_options so = deap_sweep_default_options();
  so.lp_min = 3;
  so.lp_max = 4;
  so.n_lp = 3;
  so.sim.dynamics = DEAP_DYNAMICS_QUASI_STATIC;
  deap_table t;
  deap_scene base;
  deap_scene_default(&base);
  assert_int_equal(deap_sweep(&m, &base, DEAP_SWEEP_PRESTRETCH, &so, &t, &e), 0);
  assert_int_equal(t.n_rows, 3);
  assert_string_equal(t.columns[1], "stretch_act");
  TU_ASSERT_REL(t.data[2 * t.n_cols + 0], 4.0, 1e-15, "lp");
  TU_ASSERT_REL(t.data[2 * t.n_cols + 1], 1.5, 1e-15, "lact at lp = 4");
  deap_table_free(&t);
}

static void test_paper_capacitance(void **state) {
  (void)state;
  deap_scene s;
  read_scene("paper-experiment-lp4.json", &s);
  const double C = deap_scene_capacitance(&s, s.prestretch);
  TU_ASSERT_REL(C, 8.8541878128e-12 * 4.7 * 1e-4 / 63e-6, 1e-12, "C of 1 cm^2, 63 um, er 4.7");
  assert_true(fabs(C - 66e-12) < 0.1e-12);     /* 66 pF */
  assert_true(fabs(C - 66.2e-12) < 0.005 * 66.2e-12); /* measured 66.2 pF within 0.5 % */
}

/* ---------- fidelity ---------- */

static void test_reduced_vs_full_every_scene(void **state) {
  (void)state;
  char dir[1024];
  snprintf(dir, sizeof dir, "%s/datasets/scenes", DEAP_SOURCE_DIR);
  DIR *d = opendir(dir);
  assert_non_null(d);
  struct dirent *de;
  int n = 0;
  while ((de = readdir(d))) {
    const size_t len = strlen(de->d_name);
    if (len < 6 || strcmp(de->d_name + len - 5, ".json")) continue;
    deap_scene s;
    read_scene(de->d_name, &s);
    /* each scene with the material it is meant for: the pull-in check is neo-Hookean */
    const deap_material m = strstr(de->d_name, "neo-hookean") ? neo_hookean(5e4) : visco();
    deap_sim_options o = deap_sim_default_options();
    deap_sim_result red, full;
    deap_error e;
    int rc = deap_simulate(&m, &s, &o, &red, &e);
    if (rc) fail_msg("%s reduced: %s", de->d_name, e.message);
    o.full = 1;
    rc = deap_simulate(&m, &s, &o, &full, &e);
    if (rc) fail_msg("%s full: %s", de->d_name, e.message);
    assert_true(full.full);
    const double diff = fabs(red.energy_converted_J - full.energy_converted_J);
    const double bound = red.error_bound_J + full.error_bound_J;
    if (!(diff <= bound))
      fail_msg("%s: reduced %.10g vs full %.10g J, diff %.3g > bound %.3g", de->d_name,
               red.energy_converted_J, full.energy_converted_J, diff, bound);
    const double wdiff = fabs(red.work_in_J - full.work_in_J);
    const double wbound = red.work_error_bound_J + full.work_error_bound_J;
    if (!(wdiff <= wbound))
      fail_msg("%s: work reduced %.10g vs full %.10g J, diff %.3g > bound %.3g", de->d_name,
               red.work_in_J, full.work_in_J, wdiff, wbound);
    print_message("%-28s reduced %.6g J (%s) full %.6g J |diff| %.3g <= bound %.3g\n", de->d_name,
                  red.energy_converted_J, red.quasi_static ? "quasi-static" : "dynamic",
                  full.energy_converted_J, diff, bound);
    n++;
  }
  closedir(d);
  assert_true(n >= 3);
}

static void test_fidelity_folds_and_reports(void **state) {
  (void)state;
  deap_scene s;
  deap_scene_default(&s);
  s.boundary = DEAP_BOUNDARY_PRESCRIBED; /* conversion independent of the stiffness */
  s.frequency_Hz = 1.0;                  /* the time scales visco() is built around */
  const deap_material m = visco();
  deap_sim_result r;
  deap_error e;
  assert_int_equal(deap_simulate(&m, &s, NULL, &r, &e), 0);
  assert_true(r.quasi_static);
  int frozen = 0, relaxed = 0;
  for (size_t i = 0; i < r.n_items; i++) {
    if (!strcmp(r.items[i].name, "prony_3")) frozen = !strcmp(r.items[i].action, "folded-frozen");
    if (!strcmp(r.items[i].name, "prony_1")) relaxed = !strcmp(r.items[i].action, "folded-relaxed");
  }
  assert_true(frozen);
  assert_true(relaxed);
  assert_int_equal(r.n_prony_kept, 1);
  char *json = deap_sim_result_to_json(&s, &r);
  assert_non_null(json);
  json_t *root = json_loads(json, 0, NULL);
  free(json);
  assert_non_null(root);
  const char *keys[] = {"stretch_max", "stretch_min", "capacitance_max_F", "capacitance_min_F",
                        "energy_converted_J", "losses_J", "energy_harvested_J",
                        "energy_density_J_per_kg", "power_W", "work_in_J", "dissipated_J"};
  json_t *cyc = json_object_get(root, "cycle");
  for (size_t i = 0; i < sizeof keys / sizeof keys[0]; i++)
    if (!json_object_get(cyc, keys[i])) fail_msg("cycle lacks %s", keys[i]);
  json_t *lim = json_object_get(root, "limits");
  assert_non_null(json_object_get(lim, "first_limit"));
  assert_non_null(json_object_get(lim, "margins"));
  assert_non_null(json_object_get(lim, "pull_in_stretch"));
  assert_non_null(json_object_get(lim, "pull_in_voltage_V"));
  json_t *fid = json_object_get(root, "fidelity");
  assert_true(json_array_size(json_object_get(fid, "dropped")) >= 3); /* inertia, 2 Prony */
  assert_non_null(json_object_get(root, "scene"));
  assert_non_null(json_object_get(root, "units"));
  json_decref(root);
}


/* ---------- scenes ---------- */

static void test_default_scene_is_shipped_file(void **state) {
  (void)state;
  deap_scene a, b;
  deap_scene_default(&a);
  read_scene("paper-design-lp3.json", &b);
  assert_string_equal(a.name, b.name);
  assert_string_equal(a.description, b.description);
  const double *x[] = {&a.side_m, &a.thickness_m, &a.prestretch, &a.stretch_act, &a.voltage_V,
                       &a.frequency_Hz, &a.gravity_m_per_s2, &a.density_kg_per_m3,
                       &a.permittivity, &a.breakdown.field_V_per_m, &a.breakdown.exponent,
                       &a.series_resistance_ohm, &a.rupture_area_stretch,
                       &a.actuation_voltage_V, &a.phase_fraction[0], &a.phase_fraction[1],
                       &a.phase_fraction[2]};
  for (size_t i = 0; i < sizeof x / sizeof x[0]; i++) {
    const double va = *x[i], vb = *(const double *)((const char *)&b + ((const char *)x[i] - (const char *)&a));
    if (!(va == vb || tu_relerr(va, vb) < 1e-15)) fail_msg("field %zu: %.17g vs %.17g", i, va, vb);
  }
  assert_true(isnan(b.mass_kg) && isnan(a.mass_kg));
  assert_true(isinf(b.film_resistance_ohm) && isinf(b.resistivity_ohm_m));
  assert_int_equal(a.cycle, b.cycle);
  assert_int_equal(a.boundary, b.boundary);
  assert_int_equal(a.actuation, b.actuation);
  assert_int_equal(a.dynamics, b.dynamics);
  /* round trip through the writer */
  char *text = deap_scene_to_json(&a);
  deap_scene c;
  deap_error e;
  assert_int_equal(deap_scene_parse(text, "roundtrip", NULL, &c, &e), 0);
  free(text);
  TU_ASSERT_REL(c.voltage_V, a.voltage_V, 1e-15, "round trip voltage");
  TU_ASSERT_REL(c.side_m, a.side_m, 1e-15, "round trip side");
}

static void expect_scene_error(const char *json, int code, const char *key) {
  deap_scene s;
  deap_error e;
  deap_error_clear(&e);
  const int rc = deap_scene_parse(json, "test", NULL, &s, &e);
  if (rc != code) fail_msg("expected %d for %s, got %d (%s)", code, json, rc, e.message);
  if (key && strcmp(e.column_name, key))
    fail_msg("expected key %s for %s, got '%s' (%s)", key, json, e.column_name, e.message);
  if (key && !strstr(e.message, key) && strcmp(e.column_name, key))
    fail_msg("message does not name %s: %s", key, e.message);
}

static void test_bad_scenes(void **state) {
  (void)state;
#define OKG0 "\"side_m\": 0.01, \"thickness_m\": 0.001"
#define OKG OKG0 ", \"prestretch\": 1"
  /* the pre-stretch is required (issue 13 #11: its old default 1 ran a bare film to rupture) */
  expect_scene_error("{" OKG0 ", \"voltage_V\": 100}", DEAP_ESCENE, "prestretch");
  expect_scene_error("{\"thickness_m\": 0.001, \"voltage_V\": 100}", DEAP_ESCENE, "side_m");
  expect_scene_error("{\"side_m\": 0.01, \"thickness_m\": -0.001, \"voltage_V\": 100, \"prestretch\": 1}",
                     DEAP_ESCENE, "thickness_m");
  expect_scene_error("{" OKG0 ", \"voltage_V\": 100, \"prestretch\": 0.9}", DEAP_ESCENE,
                     "prestretch");
  expect_scene_error("{" OKG ", \"voltage_V\": 100, \"stretch_act\": 0.5}", DEAP_ESCENE,
                     "stretch_act");
  /* beyond any film (and where the solvers would only grind): refused at once */
  expect_scene_error("{" OKG ", \"voltage_V\": 100, \"stretch_act\": 1e10}", DEAP_ESCENE,
                     "stretch_act");
  expect_scene_error("{" OKG0 ", \"voltage_V\": 100, \"prestretch\": 3, \"stretch_max\": 91}",
                     DEAP_ESCENE, "stretch_max");
  expect_scene_error("{" OKG0 ", \"voltage_V\": 100, \"prestretch\": 31}", DEAP_ESCENE, "prestretch");
  /* a rupture limit beyond the cap would make every prestretch-sweep point unreachable */
  expect_scene_error("{" OKG ", \"voltage_V\": 100, \"rupture_area_stretch\": 1600}", DEAP_ESCENE,
                     "rupture_area_stretch");
  expect_scene_error("{" OKG0 ", \"voltage_V\": 100, \"prestretch\": 3, \"stretch_max\": 2}",
                     DEAP_ESCENE, "stretch_max");
  expect_scene_error("{" OKG0 ", \"voltage_V\": 100, \"prestretch\": 2, \"stretch_act\": 2, "
                     "\"stretch_max\": 5}", DEAP_ESCENE, "stretch_max");
  expect_scene_error("{" OKG ", \"voltage_V\": 1e6}", DEAP_ESCENE, "voltage_V");
  expect_scene_error("{" OKG ", \"field_V_per_m\": 2e8}", DEAP_ESCENE, "field_V_per_m");
  expect_scene_error("{" OKG ", \"voltage_V\": 100, \"colour\": \"red\"}", DEAP_ESCENE,
                     "colour");
  expect_scene_error("{" OKG0 ", \"voltage_V\": 100, \"side_at_prestretch_m\": 0.02}",
                     DEAP_ESCENE, "side_at_prestretch_m");
  expect_scene_error("{" OKG ", \"voltage_V\": 100, \"field_V_per_m\": 1e6}", DEAP_ESCENE,
                     "field_V_per_m");
  expect_scene_error("{" OKG ", \"voltage_V\": 100, \"area_ratio\": 0.5}", DEAP_ESCENE,
                     "area_ratio");
  expect_scene_error("{" OKG ", \"voltage_V\": 100, \"boundary\": \"frame\", \"area_ratio\": 1.5}",
                     DEAP_ESCENE, "area_ratio");
  expect_scene_error("{" OKG ", \"voltage_V\": 100, \"cycle\": \"sometimes\"}", DEAP_ESCENE,
                     "cycle");
  expect_scene_error("{" OKG ", \"voltage_V\": 100, \"breakdown\": {\"law\": \"power\"}}",
                     DEAP_ESCENE, "breakdown.exponent");
  expect_scene_error("{" OKG ", \"voltage_V\": 100, \"breakdown\": {\"Eb\": 1}}", DEAP_ESCENE,
                     "breakdown.Eb");
  expect_scene_error("{" OKG ", \"voltage_V\": 100, \"frequency_Hz\": 1, "
                     "\"phase_durations_s\": [1, 1, 1]}", DEAP_ESCENE, "phase_durations_s");
  expect_scene_error("{" OKG ", \"voltage_V\": 100, \"phase_fractions\": [0.5, 0.5, 0.5]}",
                     DEAP_ESCENE, "phase_fractions");
  expect_scene_error("{" OKG ", \"voltage_V\": 100, \"gravity_m_per_s2\": 9.81, "
                     "\"boundary\": \"prescribed\"}", DEAP_ESCENE, "gravity_m_per_s2");
  expect_scene_error("{" OKG ", \"voltage_V\": 100, \"actuation\": \"electrical\"}", DEAP_ESCENE,
                     "actuation_voltage_V");
  expect_scene_error("{" OKG ", \"actuation\": \"electrical\", \"actuation_voltage_V\": 2e5, "
                     "\"voltage_V\": 100}", DEAP_ESCENE, "actuation_voltage_V");
  expect_scene_error("{" OKG ", \"voltage_V\": \"high\"}", DEAP_ESCENE, "voltage_V");
  expect_scene_error("{" OKG ", \"voltage_V\": 100,", DEAP_EPARSE, NULL);
  expect_scene_error("[1, 2]", DEAP_EPARSE, NULL);
  /* a good one */
  expect_scene_error("{" OKG ", \"voltage_V\": 100, \"film_resistance_ohm\": null}", DEAP_OK,
                     NULL);
  /* a scene built in code goes through the same checks */
  deap_scene s;
  deap_scene_default(&s);
  s.stretch_act = 0.8;
  deap_error e;
  assert_int_equal(deap_scene_validate(&s, &e), DEAP_ESCENE);
  assert_string_equal(e.column_name, "stretch_act");
  deap_sim_result r;
  const deap_material m = elastic();
  assert_int_equal(deap_simulate(&m, &s, NULL, &r, &e), DEAP_ESCENE);
  char path[64] = "/nonexistent/scene.json";
  assert_int_equal(deap_scene_read(path, NULL, &s, &e), DEAP_EIO);
#undef OKG
#undef OKG0
}

static void test_options_errors(void **state) {
  (void)state;
  deap_scene s;
  deap_scene_default(&s);
  const deap_material m = elastic();
  deap_sim_options o = deap_sim_default_options();
  deap_sim_result r;
  deap_error e;
  o.integrator = "euler";
  assert_int_equal(deap_simulate(&m, &s, &o, &r, &e), DEAP_EINVAL);
  o = deap_sim_default_options();
  o.rtol = 0;
  assert_int_equal(deap_simulate(&m, &s, &o, &r, &e), DEAP_EINVAL);
  deap_material bad = visco();
  bad.tau[1] = -1;
  assert_int_equal(deap_simulate(&bad, &s, NULL, &r, &e), DEAP_EINVAL);
  /* no small-strain stiffness: not a material to simulate */
  deap_material soft = elastic();
  soft.C10 = -1.0;
  assert_int_equal(deap_simulate(&soft, &s, NULL, &r, &e), DEAP_EINVAL);
  assert_non_null(strstr(e.message, "C10 must be > 0"));
  soft.C10 = 0.0;
  assert_int_equal(deap_simulate(&soft, &s, NULL, &r, &e), DEAP_EINVAL);
  soft = elastic();
  soft.C30 = NAN;
  assert_int_equal(deap_simulate(&soft, &s, NULL, &r, &e), DEAP_EINVAL);
}

/* ---------- trajectory, sweeps and tables ---------- */

static int count_cb(const deap_sim_sample *smp, void *user) {
  int *n = user;
  if (!(smp->stretch >= 1)) return 1;
  (*n)++;
  return 0;
}

static int stop_cb(const deap_sim_sample *smp, void *user) {
  (void)user;
  return smp->phase == 1; /* stop in the active phase */
}

static void test_trajectory_and_sweeps(void **state) {
  (void)state;
  deap_scene s;
  deap_scene_default(&s);
  const deap_material m = visco();
  deap_sim_options o = deap_sim_default_options();
  int n = 0;
  deap_sim_sample buf[64];
  o.trajectory = count_cb;
  o.user_data = &n;
  o.buffer = buf;
  o.buffer_len = 64;
  deap_sim_result r;
  deap_error e;
  assert_int_equal(deap_simulate(&m, &s, &o, &r, &e), 0);
  assert_true(n >= 3 * 64);
  assert_int_equal(r.n_samples, 64);
  TU_ASSERT_REL(buf[0].stretch, 3.0, 1e-15, "first sample at lp");
  /* a callback that stops the run: its own code, in both dynamics */
  for (int dyn = 0; dyn < 2; dyn++) {
    deap_sim_options so = deap_sim_default_options();
    so.trajectory = stop_cb;
    so.dynamics = dyn ? DEAP_DYNAMICS_DYNAMIC : DEAP_DYNAMICS_QUASI_STATIC;
    assert_int_equal(deap_simulate(&m, &s, &so, &r, &e), DEAP_ESTOPPED);
  }
  /* the simulator's inner-loop stress (hyperelastic: P = Pe) is the model's Yeoh stress */
  {
    const deap_material el = elastic();
    const double C[3] = {el.C10, el.C20, el.C30};
    o.trajectory = NULL;
    assert_int_equal(deap_simulate(&el, &s, &o, &r, &e), 0);
    for (size_t i = 0; i < r.n_samples; i++)
      TU_ASSERT_REL(buf[i].stress_Pa,
                    deap_yeoh_stress(DEAP_MODE_EQUIBIAXIAL, C, buf[i].stretch, NULL, NULL), 1e-13,
                    "equibiaxial Yeoh stress");
  }

  deap_sweep_options so = deap_sweep_default_options();
  so.n_lp = 4;
  so.n_lact = 5;
  so.n_f = 4;
  so.sim.dynamics = DEAP_DYNAMICS_QUASI_STATIC;
  deap_table t;
  assert_int_equal(deap_sweep(&m, &s, DEAP_SWEEP_AREA, &so, &t, &e), 0);
  assert_int_equal(t.n_rows, 20);
  char *dir = tu_tempdir();
  char path[512];
  snprintf(path, sizeof path, "%s/area.csv", dir);
  assert_int_equal(deap_table_write(path, &t, 0, 0, &e), 0);
  assert_int_equal(deap_table_write(path, &t, 0, 0, &e), DEAP_EEXIST);
  deap_table_free(&t);
  assert_int_equal(deap_sweep(&m, &s, DEAP_SWEEP_FREQUENCY, &so, &t, &e), 0);
  assert_int_equal(t.n_rows, 4);
  TU_ASSERT_REL(t.data[0], 0.1, 1e-12, "f_min");
  TU_ASSERT_REL(t.data[3 * t.n_cols], 100.0, 1e-12, "f_max");
  snprintf(path, sizeof path, "%s/freq.json", dir);
  assert_int_equal(deap_table_write(path, &t, 0, 0, &e), 0);
  json_error_t je;
  json_t *root = json_load_file(path, 0, &je);
  assert_non_null(root);
  assert_int_equal(json_array_size(json_object_get(root, "rows")), 4);
  json_decref(root);
  deap_table_free(&t);
  tu_rmtree(dir);
  free(dir);
}

/* ---------- the command line ---------- */

static void test_cli_simulate(void **state) {
  (void)state;
  char out[65536];
  char cmd[2048];
  snprintf(cmd, sizeof cmd, "%s simulate --help", DEAP_CLI);
  if (tu_run(cmd, out, sizeof out) != 0 || !strstr(out, "simulate PARAMS.json"))
    fail_msg("deapfit simulate --help failed or lacks its usage line: %s", out);
  char *dir = tu_tempdir();
  deap_params *p = malloc(sizeof *p);
  deap_params_init(p);
  p->material = visco();
  char params[512], traj[512];
  snprintf(params, sizeof params, "%s/p.json", dir);
  snprintf(traj, sizeof traj, "%s/t.csv", dir);
  deap_error e;
  assert_int_equal(deap_params_write(params, p, 0, &e), 0);
  free(p);
  snprintf(cmd, sizeof cmd, "%s simulate %s --json --trajectory %s", DEAP_CLI, params, traj);
  assert_int_equal(tu_run(cmd, out, sizeof out), 0);
  json_error_t je;
  json_t *root = json_loads(out, 0, &je);
  if (!root) fail_msg("simulate --json is not JSON: %s", je.text);
  assert_non_null(json_object_get(json_object_get(root, "cycle"), "energy_harvested_J"));
  json_decref(root);
  assert_int_not_equal(tu_run(cmd, out, sizeof out), 0); /* trajectory exists, no --force */
  /* out-of-range options: a usage exit with a message naming the option (issue 13) */
  {
    static const char *const bad[][2] = {{"--cycles 0", "--cycles"}, {"--cycles 1000000", "--cycles"},
                                         {"--cycles often", "--cycles"}, {"--cycle-tol 2", "--cycle-tol"},
                                         {"--rtol 0", "--rtol"}};
    for (size_t i = 0; i < sizeof bad / sizeof bad[0]; i++) {
      char c2[2048];
      snprintf(c2, sizeof c2, "%s simulate %s %s", DEAP_CLI, params, bad[i][0]);
      const int rc = tu_run(c2, out, sizeof out);
      if (rc != 2 || !strstr(out, bad[i][1])) fail_msg("%s: exit %d, '%s'", bad[i][0], rc, out);
    }
  }
  snprintf(cmd, sizeof cmd, "%s simulate %s %s/datasets/scenes/paper-experiment-lp4.json",
           DEAP_CLI, params, DEAP_SOURCE_DIR);
  assert_int_equal(tu_run(cmd, out, sizeof out), 0);
  assert_non_null(strstr(out, "pF"));
  assert_non_null(strstr(out, "first limit crossed"));
  snprintf(cmd, sizeof cmd, "%s sweep %s --kind frequency -o %s/f.csv", DEAP_CLI, params, dir);
  assert_int_equal(tu_run(cmd, out, sizeof out), 0);
  /* the first limit is named in sweep files, CSV and JSON alike */
  snprintf(cmd, sizeof cmd, "%s sweep %s --kind prestretch -o %s/sw.csv && head -2 %s/sw.csv",
           DEAP_CLI, params, dir, dir);
  assert_int_equal(tu_run(cmd, out, sizeof out), 0);
  assert_non_null(strstr(out, ",first_limit,"));
  assert_non_null(strstr(out, ",rupture,") ? out : strstr(out, ",none,"));
  snprintf(cmd, sizeof cmd, "%s sweep %s --kind prestretch -o %s/sw.json", DEAP_CLI, params, dir);
  if (tu_run(cmd, out, sizeof out)) fail_msg("%s: %s", cmd, out);
  char jpath[512];
  snprintf(jpath, sizeof jpath, "%s/sw.json", dir);
  json_t *sw = json_load_file(jpath, 0, &je);
  if (!sw) fail_msg("sweep JSON: %s", je.text);
  json_t *cols = json_object_get(sw, "columns"), *row0 = json_array_get(json_object_get(sw, "rows"), 0);
  size_t fl = json_array_size(cols);
  for (size_t j = 0; j < json_array_size(cols); j++)
    if (!strcmp(json_string_value(json_array_get(cols, j)), "first_limit")) fl = j;
  assert_true(fl < json_array_size(cols));
  const char *name = json_string_value(json_array_get(row0, fl));
  assert_non_null(name);
  int known = !strcmp(name, "none");
  for (int k = 0; k < DEAP_N_LIMITS; k++) known |= !strcmp(name, deap_limit_name(k));
  assert_true(known);
  json_decref(sw);
  tu_rmtree(dir);
  free(dir);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_pull_in_neo_hookean),
      cmocka_unit_test(test_energy_constant_voltage),
      cmocka_unit_test(test_energy_constant_charge),
      cmocka_unit_test(test_energy_balance_dynamic),
      cmocka_unit_test(test_dynamic_tends_to_quasi_static),
      cmocka_unit_test(test_tiny_mass_implicit),
      cmocka_unit_test(test_paper_rupture_lp4),
      cmocka_unit_test(test_paper_capacitance),
      cmocka_unit_test(test_reduced_vs_full_every_scene),
      cmocka_unit_test(test_fidelity_folds_and_reports),
      cmocka_unit_test(test_default_scene_is_shipped_file),
      cmocka_unit_test(test_bad_scenes),
      cmocka_unit_test(test_options_errors),
      cmocka_unit_test(test_trajectory_and_sweeps),
      cmocka_unit_test(test_cli_simulate),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
