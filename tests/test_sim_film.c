/* The simulator's active film honours the material's formulation and slack model: on a
 * homogeneous (equibiaxial, prescribed-stretch) quasi-static cycle its nominal stress equals
 * deap_qlv_stress(DEAP_MODE_EQUIBIAXIAL) on the same stretch history, which test_slack.c checks
 * against closed forms (a taut cycle, a cycle that goes slack with the "film" and the "cut"
 * models, the Cauchy formulation on a ramp); a cycle that stays taut is bit for bit the same
 * with every slack model. */
#include "testutil.h"
#include "deapfit/model.h"
#include "deapfit/sim.h"
#include "sim_result_internal.h"

#include <math.h>
#include <stdio.h>
#include <string.h>

enum { STEPS = 200, NBUF = 4 * STEPS };

/* A prescribed-stretch cycle lp -> lp lact -> lp, then held at lp, at 0.2 Hz, 1 V (negligible
 * electrostatics). */
static deap_scene scene(double lp, double lact) {
  deap_scene s;
  deap_scene_init(&s);
  s.side_m = 0.01;
  s.thickness_m = 1e-3;
  s.prestretch = lp;
  s.stretch_act = lact;
  s.voltage_V = 1.0;
  s.frequency_Hz = 0.2;
  s.boundary = DEAP_BOUNDARY_PRESCRIBED;
  s.dynamics = DEAP_DYNAMICS_QUASI_STATIC;
  return s;
}

static deap_material material(deap_formulation form, deap_slack slack) {
  return (deap_material){.C10 = 2.5e4, .C20 = -100, .C30 = 2, .n_prony = 2, .g = {0.45, 0.3},
                         .tau = {0.4, 3.0}, .formulation = form, .slack = slack};
}

typedef struct run {
  deap_sim_sample buf[NBUF];
  size_t n;
  deap_sim_result res;
} run;

static void simulate(const deap_material *m, const deap_scene *s, run *r) {
  deap_sim_options o = deap_sim_default_options();
  o.qs_steps = STEPS;
  o.samples_per_phase = STEPS;
  o.fidelity_tol = 0; /* every Prony term kept */
  o.buffer = r->buf;
  o.buffer_len = NBUF;
  deap_error err;
  if (deap_simulate(m, s, &o, &r->res, &err)) fail_msg("simulate: %s", err.message);
  assert_int_equal(r->res.n_prony_kept, m->n_prony);
  r->n = r->res.n_samples;
  assert_true(r->n > 3 * STEPS && r->n <= NBUF);
}

/* The oracle: deap_qlv_stress on the samples' stretch history (one sample per quasi-static step;
 * the phase-boundary samples, repeated to rounding, dropped), after a hold at lp long enough (1e4 s, 2500 of
 * the slowest tau) to relax it, as the simulator starts. Returns the worst difference relative
 * to the peak stress; *n_zero counts the simulator's samples at exactly zero stress. */
static double worst_vs_qlv(const deap_material *m, const deap_scene *s, const run *r, size_t *n_zero) {
  static double t[NBUF + 1], l[NBUF + 1], P[NBUF + 1], Ps[NBUF + 1];
  size_t n = 1;
  t[0] = -1e4;
  l[0] = s->prestretch;
  *n_zero = 0;
  for (size_t i = 0; i < r->n; i++) {
    if (i > 0 && !(r->buf[i].time_s > t[n - 1] + 1e-12)) continue; /* a phase's first sample */
    t[n] = r->buf[i].time_s;
    l[n] = r->buf[i].stretch;
    Ps[n] = r->buf[i].stress_Pa;
    *n_zero += Ps[n] == 0.0;
    n++;
  }
  assert_int_equal(deap_qlv_stress(m, DEAP_MODE_EQUIBIAXIAL, t, l, n, P, NULL), 0);
  double peak = 0, worst = 0;
  for (size_t i = 1; i < n; i++) peak = fmax(peak, fabs(P[i]));
  for (size_t i = 1; i < n; i++) worst = fmax(worst, fabs(Ps[i] - P[i]) / peak);
  return worst;
}

/* Taut (lp 3 to 3.9): the simulator equals the QLV model, no slack is reported, and the slack
 * models "film", "cut" and "none" give bit-identical samples and energies. */
static void test_taut_cycle(void **state) {
  (void)state;
  static run r[3];
  const deap_scene s = scene(3.0, 1.3);
  for (int sl = 0; sl < 3; sl++) {
    const deap_material m = material(DEAP_FORM_QLV_NOMINAL, (deap_slack)sl);
    simulate(&m, &s, &r[sl]);
    size_t nz;
    const double w = worst_vs_qlv(&m, &s, &r[sl], &nz);
    printf("taut, slack %-4s: worst |sim - qlv| / peak = %.3g, zero samples %zu\n",
           deap_slack_name((deap_slack)sl), w, nz);
    assert_true(w < 1e-12);
    assert_int_equal(nz, 0);
    assert_null(strstr(r[sl].res.warnings, "slack"));
    assert_null(strstr(r[sl].res.warnings, "compression"));
    assert_true(r[sl].res.margin[DEAP_LIMIT_TENSION] > 0);
  }
  for (int sl = 1; sl < 3; sl++) {
    assert_int_equal(r[sl].n, r[0].n);
    for (size_t i = 0; i < r[0].n; i++) { /* field by field (the struct has padding) */
      const deap_sim_sample *a = &r[sl].buf[i], *b = &r[0].buf[i];
      const double fa[9] = {a->time_s, a->stretch, a->velocity, a->voltage_V, a->charge_C,
                            a->capacitance_F, a->field_V_per_m, a->stress_Pa, a->force_N};
      const double fb[9] = {b->time_s, b->stretch, b->velocity, b->voltage_V, b->charge_C,
                            b->capacitance_F, b->field_V_per_m, b->stress_Pa, b->force_N};
      assert_int_equal(a->phase, b->phase);
      assert_memory_equal(fa, fb, sizeof fa);
    }
    assert_memory_equal(&r[sl].res.energy_converted_J, &r[0].res.energy_converted_J, sizeof(double));
    assert_memory_equal(&r[sl].res.dissipated_J, &r[0].res.dissipated_J, sizeof(double));
  }
}

/* Slack (lp 1.2 to 3.6, back at the same rate, then held): the film's relaxed stress at the end
 * of the unloading would be compressive. Each slack model equals the QLV model's own
 * (deap_qlv_stress with that model) and the simulator warns; "film" and "cut" differ in the hold,
 * where the film's own stretch recovers and the grip takes it up again, and "none" compresses. */
static void test_slack_cycle(void **state) {
  (void)state;
  static run r[3];
  const deap_scene s = scene(1.2, 3.0);
  double hold_diff = 0;
  for (int sl = 0; sl < 3; sl++) {
    const deap_material m = material(DEAP_FORM_QLV_NOMINAL, (deap_slack)sl);
    simulate(&m, &s, &r[sl]);
    size_t nz;
    const double w = worst_vs_qlv(&m, &s, &r[sl], &nz);
    double Pmin = INFINITY;
    for (size_t i = 0; i < r[sl].n; i++) Pmin = fmin(Pmin, r[sl].buf[i].stress_Pa);
    printf("slack %-4s: worst |sim - qlv| / peak = %.3g, zero samples %zu, min stress %.4g Pa\n  %s\n",
           deap_slack_name((deap_slack)sl), w, nz, Pmin, r[sl].res.warnings);
    assert_true(w < 1e-12);
    if (sl == DEAP_SLACK_NONE) {
      assert_true(Pmin < -1e3);
      assert_non_null(strstr(r[sl].res.warnings, "carries compression"));
    } else {
      assert_true(Pmin == 0.0 && nz > 20);
      assert_non_null(strstr(r[sl].res.warnings, "went slack"));
      /* a slack film is wrinkled: the loss-of-tension limit is crossed */
      assert_true(r[sl].res.margin[DEAP_LIMIT_TENSION] < 0);
    }
  }
  for (size_t i = 0; i < r[1].n; i++)
    if (r[1].buf[i].phase == 2)
      hold_diff = fmax(hold_diff, fabs(r[DEAP_SLACK_FILM].buf[i].stress_Pa - r[DEAP_SLACK_CUT].buf[i].stress_Pa));
  printf("hold at lp: max |film - cut| = %.4g Pa\n", hold_diff);
  assert_true(hold_diff > 100);
}

/* The Cauchy formulation: on the taut cycle (smooth ramps up and down, then a hold) the
 * simulator equals deap_qlv_stress with the Cauchy driver and differs from the nominal model by
 * more than 1 % of the peak on the ramps; on the slack cycle its slack film equals the QLV one. */
static void test_cauchy(void **state) {
  (void)state;
  static run rc, rn;
  const deap_scene s = scene(3.0, 1.3);
  const deap_material mc = material(DEAP_FORM_QLV_CAUCHY, DEAP_SLACK_FILM);
  const deap_material mn = material(DEAP_FORM_QLV_NOMINAL, DEAP_SLACK_FILM);
  simulate(&mc, &s, &rc);
  simulate(&mn, &s, &rn);
  size_t nz;
  const double w = worst_vs_qlv(&mc, &s, &rc, &nz);
  double peak = 0, diff = 0;
  for (size_t i = 0; i < rc.n; i++) {
    peak = fmax(peak, rn.buf[i].stress_Pa);
    diff = fmax(diff, fabs(rc.buf[i].stress_Pa - rn.buf[i].stress_Pa));
  }
  printf("Cauchy, taut: worst |sim - qlv| / peak = %.3g; |Cauchy - nominal| up to %.3g of peak\n", w,
         diff / peak);
  assert_true(w < 1e-12);
  assert_true(diff > 0.01 * peak);
  const deap_scene s2 = scene(1.2, 3.0);
  simulate(&mc, &s2, &rc);
  const double w2 = worst_vs_qlv(&mc, &s2, &rc, &nz);
  printf("Cauchy, slack film: worst |sim - qlv| / peak = %.3g, zero samples %zu\n", w2, nz);
  assert_true(w2 < 1e-12 && nz > 20);
}

/* The dynamic (ODE) film: the continuous slack film, d/dt (s_el D + sum h) = 0 while slack, on
 * the slack cycle with inertia, against the quasi-static run (its recursion exact for the driver
 * linear over each of its 200 steps): the same stress to 1e-3 of the peak, and slack at the
 * same samples but a few at the switching instants. */
static void test_dynamic_slack(void **state) {
  (void)state;
  static run rq, rd;
  deap_scene s = scene(1.2, 3.0);
  const deap_material m = material(DEAP_FORM_QLV_NOMINAL, DEAP_SLACK_FILM);
  simulate(&m, &s, &rq);
  s.dynamics = DEAP_DYNAMICS_DYNAMIC;
  simulate(&m, &s, &rd);
  assert_false(rd.res.quasi_static);
  assert_int_equal(rd.n, rq.n);
  double peak = 0, diff = 0;
  int mismatch = 0;
  for (size_t i = 0; i < rq.n; i++) {
    TU_ASSERT_REL(rd.buf[i].time_s, rq.buf[i].time_s, 1e-12, "same sample times");
    peak = fmax(peak, rq.buf[i].stress_Pa);
    diff = fmax(diff, fabs(rd.buf[i].stress_Pa - rq.buf[i].stress_Pa));
    mismatch += (rd.buf[i].stress_Pa == 0.0) != (rq.buf[i].stress_Pa == 0.0);
  }
  printf("dynamic vs quasi-static slack film: max |diff| / peak = %.3g, slack flags differing at %d "
         "samples\n  %s\n", diff / peak, mismatch, rd.res.warnings);
  assert_true(diff <= 1e-3 * peak);
  assert_true(mismatch <= 4);
  assert_non_null(strstr(rd.res.warnings, "went slack"));
}

/* The pull-in estimate's static law honours the formulation: a free film under a dead load at
 * lp = 1.5, one Prony term frozen over the active phase (folded: s_el + g, and the constant
 * relaxed stress P_off = -g D(lp), nominal P_off / l for the Cauchy driver D = l Pe), one relaxed.
 * Oracle: the first maximum of V(l) = sqrt(G H0 / (eps L0 l^3)), G = L0 H0 P(l) - F1 (F1 the
 * relaxed film's force at lp, g_inf Pe(lp)), by a scan and golden-section refinement. */
static double pull_V(deap_formulation form, const deap_material *m, const deap_scene *s, double l) {
  const double C[3] = {m->C10, m->C20, m->C30}, lp = s->prestretch, g_inf = 1 - m->g[0] - m->g[1];
  const double pe = deap_yeoh_stress(DEAP_MODE_EQUIBIAXIAL, C, l, NULL, NULL);
  const double pe_lp = deap_yeoh_stress(DEAP_MODE_EQUIBIAXIAL, C, lp, NULL, NULL);
  const double cy = form == DEAP_FORM_QLV_CAUCHY;
  const double P_off = -m->g[0] * (cy ? lp * pe_lp : pe_lp); /* term 0 frozen, term 1 relaxed */
  const double P = (g_inf + m->g[0]) * pe + (cy ? P_off / l : P_off);
  const double L0 = s->side_m, H0 = s->thickness_m, eps = DEAP_EPSILON0 * s->permittivity;
  const double G = L0 * H0 * (P - g_inf * pe_lp);
  return G > 0 ? sqrt(G * H0 / (eps * L0 * l * l * l)) : 0;
}

static void test_pull_in_formulation(void **state) {
  (void)state;
  deap_scene s;
  deap_scene_init(&s);
  s.side_m = 0.01;
  s.thickness_m = 1e-3;
  s.prestretch = 1.5;
  s.boundary = DEAP_BOUNDARY_DEAD_LOAD;
  s.frequency_Hz = 1;
  s.voltage_V = 1000;
  double lc[2], Vc[2];
  for (int f = 0; f < 2; f++) {
    const deap_formulation form = f ? DEAP_FORM_QLV_CAUCHY : DEAP_FORM_QLV_NOMINAL;
    deap_material m = material(form, DEAP_SLACK_NONE);
    m.tau[0] = 1e6, m.tau[1] = 1e-3; /* frozen, relaxed over the 1/3 s active phase */
    deap_error e;
    if (deap_pull_in(&m, &s, &lc[f], &Vc[f], &e)) fail_msg("pull-in: %s", e.message);
    double a = s.prestretch * 1.0001, b = a;
    for (double x = a; x < 20 * s.prestretch; x *= 1.001) {
      if (pull_V(form, &m, &s, x * 1.001) < pull_V(form, &m, &s, x)) {
        a = x / 1.001, b = x * 1.001;
        break;
      }
    }
    for (int it = 0; it < 200 && b - a > 1e-13 * b; it++) {
      const double x1 = b - 0.618033988749895 * (b - a), x2 = a + 0.618033988749895 * (b - a);
      if (pull_V(form, &m, &s, x1) > pull_V(form, &m, &s, x2)) b = x2;
      else a = x1;
    }
    const double l_or = 0.5 * (a + b);
    TU_ASSERT_REL(lc[f], l_or, 1e-6, "pull-in stretch vs the scanned maximum");
    TU_ASSERT_REL(Vc[f], pull_V(form, &m, &s, l_or), 1e-9, "pull-in voltage vs the scanned maximum");
  }
  if (!(fabs(Vc[1] / Vc[0] - 1) > 1e-3)) fail_msg("formulations give the same pull-in %g V", Vc[0]);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_taut_cycle),
      cmocka_unit_test(test_slack_cycle),
      cmocka_unit_test(test_cauchy),
      cmocka_unit_test(test_dynamic_slack),
      cmocka_unit_test(test_pull_in_formulation),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
