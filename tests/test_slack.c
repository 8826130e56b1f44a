/* Slack films and the Cauchy (FE-consistent) QLV formulation of deap_qlv_stress, against closed
 * forms of the hereditary integral, a quadrature of it, central differences, and the nominal
 * model where the two must agree. */
#include "testutil.h"
#include "deapfit/error.h"
#include "deapfit/fit.h"
#include "fit_cv.h"
#include "deapfit/io.h"
#include "deapfit/model.h"
#include "deapfit/params.h"
#include "deapfit/record.h"
#include "deapfit/synth.h"

#include <gsl/gsl_integration.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define NMAX 8192

static deap_material material(int K, const double *g, const double *tau, deap_formulation form,
                              deap_slack slack) {
  deap_material m = {.C10 = 2.0e4, .C20 = 150.0, .C30 = 8.0, .n_prony = K, .formulation = form,
                     .slack = slack};
  for (int k = 0; k < K; k++) {
    m.g[k] = g[k];
    m.tau[k] = tau[k];
  }
  return m;
}

/* The relaxed stress that drives the recursion: Pe (nominal) or l Pe (Cauchy), in Pa. */
static double driver(const deap_material *m, deap_mode mode, double l) {
  const double C[3] = {m->C10, m->C20, m->C30};
  const double Pe = deap_yeoh_stress(mode, C, l, NULL, NULL);
  return m->formulation == DEAP_FORM_QLV_CAUCHY ? l * Pe : Pe;
}

/* The stretch >= 1 at which the driver equals target >= 0 (bisection: an oracle independent of
 * the recursion). */
static double invert_driver(const deap_material *m, deap_mode mode, double target) {
  double lo = 1.0, hi = 2.0;
  while (driver(m, mode, hi) < target) hi *= 2.0;
  for (int it = 0; it < 200 && hi - lo > 1e-15 * hi; it++) {
    const double mid = 0.5 * (lo + hi);
    if (driver(m, mode, mid) < target) lo = mid; else hi = mid;
  }
  return 0.5 * (lo + hi);
}

static double G(const deap_material *m, double t) {
  double v = deap_material_g_inf(m);
  for (int k = 0; k < m->n_prony; k++) v += m->g[k] * exp(-t / m->tau[k]);
  return v;
}

/* ---------------------------------------------------------------------------------------------
 * The Cauchy formulation. */

/* A step in stretch (stretch[0] applied at t = 0 and held): sigma = l Pe G(t), so P = Pe G(t) in
 * both formulations. */
static void test_cauchy_step_equals_nominal(void **state) {
  (void)state;
  static double time[NMAX], stretch[NMAX], Pn[NMAX], Pc[NMAX];
  const double g[3] = {0.3, 0.2, 0.25}, tau[3] = {0.05, 1.0, 20.0};
  const size_t n = 600;
  for (int mode = 0; mode < DEAP_N_MODES; mode++) {
    deap_material mn = material(3, g, tau, DEAP_FORM_QLV_NOMINAL, DEAP_SLACK_NONE);
    deap_material mc = material(3, g, tau, DEAP_FORM_QLV_CAUCHY, DEAP_SLACK_NONE);
    for (size_t i = 0; i < n; i++) {
      time[i] = 0.1 * (double)i;
      stretch[i] = 2.7;
    }
    assert_int_equal(deap_qlv_stress(&mn, (deap_mode)mode, time, stretch, n, Pn, NULL), 0);
    assert_int_equal(deap_qlv_stress(&mc, (deap_mode)mode, time, stretch, n, Pc, NULL), 0);
    const double Pe = driver(&mn, (deap_mode)mode, 2.7);
    for (size_t i = 0; i < n; i++) {
      TU_ASSERT_REL(Pc[i], Pe * G(&mc, time[i]), 1e-12, "Cauchy step = Pe G(t)");
      TU_ASSERT_REL(Pn[i], Pe * G(&mn, time[i]), 1e-12, "nominal step = Pe G(t)");
    }
  }
}

/* A ramp of the Cauchy driver, sigma_e(l(t)) = c t to t = T, then a hold: the hereditary
 * integral in closed form, sigma = c [g_inf t + sum g_k tau_k (1 - e^{-t/tau_k})] on the ramp and
 * c [g_inf T + sum g_k tau_k (e^{-(t-T)/tau_k} - e^{-t/tau_k})] on the hold; P = sigma / l. The
 * recursion is exact for a driver linear in time over each step. */
static void test_cauchy_ramp_closed_form(void **state) {
  (void)state;
  static double time[NMAX], stretch[NMAX], P[NMAX];
  const double g[2] = {0.35, 0.4}, tau[2] = {0.3, 4.0};
  const double c = 5.0e4, T = 2.0; /* Pa/s, s */
  const size_t n = 1000;
  for (int mode = 0; mode < DEAP_N_MODES; mode++) {
    deap_material m = material(2, g, tau, DEAP_FORM_QLV_CAUCHY, DEAP_SLACK_NONE);
    for (size_t i = 0; i < n; i++) {
      time[i] = 0.01 * (double)i + 0.003 * (double)(i % 3); /* uneven steps */
      stretch[i] = invert_driver(&m, (deap_mode)mode, c * fmin(time[i], T));
    }
    /* the ramp's kink must be a sample */
    size_t ik = 0;
    while (time[ik + 1] <= T) ik++;
    time[ik] = T;
    stretch[ik] = invert_driver(&m, (deap_mode)mode, c * T);
    assert_int_equal(deap_qlv_stress(&m, (deap_mode)mode, time, stretch, n, P, NULL), 0);
    const double g_inf = deap_material_g_inf(&m);
    for (size_t i = 0; i < n; i++) {
      const double t = time[i];
      double sigma = g_inf * c * fmin(t, T);
      for (int k = 0; k < 2; k++)
        sigma += c * g[k] * tau[k] * (t <= T ? -expm1(-t / tau[k]) : exp(-(t - T) / tau[k]) - exp(-t / tau[k]));
      if (!(fabs(P[i] - sigma / stretch[i]) <= 1e-10 * c * T))
        fail_msg("mode %d t=%g: P %.17g vs closed form %.17g", mode, t, P[i], sigma / stretch[i]);
    }
  }
}

/* A ramp in stretch, l = 1 + r t: the Cauchy model against a quadrature of
 * sigma(t) = int_0^t G(t-s) r dsigma_e/dl(l(s)) ds (second-order accurate recursion: dt = 2 ms
 * keeps it within 1e-5 of the peak), and the nominal model differs by several % of the peak. */
typedef struct quad_ctx {
  const deap_material *m;
  deap_mode mode;
  double t, rate;
} quad_ctx;

static double quad_integrand(double s, void *user) {
  const quad_ctx *q = user;
  const double l = 1.0 + q->rate * s, C[3] = {q->m->C10, q->m->C20, q->m->C30};
  double dPe;
  const double Pe = deap_yeoh_stress(q->mode, C, l, NULL, &dPe);
  return G(q->m, q->t - s) * q->rate * (Pe + l * dPe);
}

static void test_cauchy_stretch_ramp_quadrature(void **state) {
  (void)state;
  static double time[NMAX], stretch[NMAX], Pc[NMAX], Pn[NMAX];
  const double g[2] = {0.35, 0.4}, tau[2] = {0.3, 4.0}, rate = 1.0;
  const size_t n = 1001;
  gsl_integration_workspace *w = gsl_integration_workspace_alloc(1000);
  for (int mode = 0; mode < DEAP_N_MODES; mode++) {
    deap_material mc = material(2, g, tau, DEAP_FORM_QLV_CAUCHY, DEAP_SLACK_NONE);
    deap_material mn = mc;
    mn.formulation = DEAP_FORM_QLV_NOMINAL;
    for (size_t i = 0; i < n; i++) {
      time[i] = 0.002 * (double)i;
      stretch[i] = 1.0 + rate * time[i];
    }
    assert_int_equal(deap_qlv_stress(&mc, (deap_mode)mode, time, stretch, n, Pc, NULL), 0);
    assert_int_equal(deap_qlv_stress(&mn, (deap_mode)mode, time, stretch, n, Pn, NULL), 0);
    const double peak = Pc[n - 1];
    double worst_diff = 0;
    for (size_t i = 0; i < n; i += 50) {
      quad_ctx q = {.m = &mc, .mode = (deap_mode)mode, .t = time[i], .rate = rate};
      gsl_function f = {.function = quad_integrand, .params = &q};
      double sigma = 0, abserr;
      if (i > 0) assert_int_equal(gsl_integration_qag(&f, 0.0, time[i], 0, 1e-12, 1000, 6, w, &sigma, &abserr), 0);
      const double P = sigma / stretch[i];
      if (!(fabs(Pc[i] - P) <= 1e-5 * peak))
        fail_msg("mode %d t=%g: Cauchy QLV %.12g vs quadrature %.12g", mode, time[i], Pc[i], P);
      worst_diff = fmax(worst_diff, fabs(Pn[i] - P) / peak);
    }
    if (!(worst_diff > 0.02))
      fail_msg("mode %d: nominal and Cauchy QLV differ by only %.3g of the peak on a ramp to 3", mode,
               worst_diff);
  }
  gsl_integration_workspace_free(w);
}

/* At small strain sigma_e = l Pe ~ Pe and P = sigma / l ~ sigma: the formulations agree to the
 * order of the strain (1e-4 here), on a cycle of amplitude 1e-4. */
static void test_cauchy_small_strain(void **state) {
  (void)state;
  static double time[NMAX], stretch[NMAX], Pc[NMAX], Pn[NMAX];
  const double g[2] = {0.35, 0.4}, tau[2] = {0.3, 4.0}, eps = 1e-4;
  const size_t n = 800;
  for (size_t i = 0; i < n; i++) {
    time[i] = 0.01 * (double)i;
    const double ph = fmod(time[i], 2.0);
    stretch[i] = 1.0 + eps * (ph < 1.0 ? ph : 2.0 - ph);
  }
  deap_material mc = material(2, g, tau, DEAP_FORM_QLV_CAUCHY, DEAP_SLACK_NONE);
  deap_material mn = mc;
  mn.formulation = DEAP_FORM_QLV_NOMINAL;
  for (int mode = 0; mode < DEAP_N_MODES; mode++) {
    assert_int_equal(deap_qlv_stress(&mc, (deap_mode)mode, time, stretch, n, Pc, NULL), 0);
    assert_int_equal(deap_qlv_stress(&mn, (deap_mode)mode, time, stretch, n, Pn, NULL), 0);
    double peak = 0, diff = 0;
    for (size_t i = 0; i < n; i++) {
      peak = fmax(peak, fabs(Pn[i]));
      diff = fmax(diff, fabs(Pc[i] - Pn[i]));
    }
    if (!(diff <= 5 * eps * peak && diff > 0))
      fail_msg("mode %d: |Cauchy - nominal| = %.3g of the peak at strain %g", mode, diff / peak, eps);
  }
}

/* ---------------------------------------------------------------------------------------------
 * Slack films: one term, closed form of a whole slack cycle. */

/* History: stretch l1 applied at t = 0 and held to t1; released to l = 1 within 1 ns; held there
 * to t2; then the driver ramps, se = c (t - t2). Closed form (one term g, tau, g_inf = 1 - g,
 * driver se, u the internal variable, stress sigma = g_inf F + g u with F the film's driver):
 *   hold: u = S1 e^{-t/tau} (S1 = se(l1)); at t1 the release would leave g (u1 - S1) < 0.
 *   cut: u follows the grip: u = (u1 - S1) e^{-(t-t1)/tau} + c tau (1 - e^{-(t-t2)/tau}) [t > t2],
 *        stress max(g_inf se + g u, 0).
 *   film: slack at once with F+ = g (S1 - u1), u+ = -g_inf (S1 - u1); while slack the stress is 0,
 *        g_inf F + g u = 0 and du/dt = -u/tau + dF/dt, so u decays as e^{-g_inf (t-t1)/tau} and
 *        F = -g u / g_inf; the grip takes the film up at tr where c (tr - t2) = F(tr); then
 *        u = u(tr) e^{-(t-tr)/tau} + c tau (1 - e^{-(t-tr)/tau}) and sigma = g_inf se + g u.
 * P = sigma (nominal) or sigma / l (Cauchy). */
typedef struct cycle {
  double l1, t1, t2, t_end, c, dt;
} cycle;

static size_t cycle_history(const deap_material *m, deap_mode mode, const cycle *cy, double *time,
                            double *stretch) {
  size_t n = 0;
  for (double t = 0; t < cy->t1 - 0.5 * cy->dt; t += cy->dt) time[n] = t, stretch[n++] = cy->l1;
  time[n] = cy->t1, stretch[n++] = cy->l1;
  time[n] = cy->t1 + 1e-9, stretch[n++] = 1.0;
  for (double t = cy->t1 + cy->dt; t < cy->t_end; t += cy->dt) {
    time[n] = t;
    stretch[n++] = t <= cy->t2 ? 1.0 : invert_driver(m, mode, cy->c * (t - cy->t2));
    if (t < cy->t2 && t + cy->dt > cy->t2) time[n] = cy->t2, stretch[n++] = 1.0; /* the kink */
  }
  return n;
}

static double cycle_closed_form(const deap_material *m, const cycle *cy, double S1, double t,
                                double l) {
  const double g = m->g[0], tau = m->tau[0], g_inf = 1.0 - g, c = cy->c;
  const double u1 = S1 * exp(-cy->t1 / tau);
  const double se = t > cy->t2 ? c * (t - cy->t2) : 0.0;
  double sigma;
  if (t <= cy->t1) {
    sigma = g_inf * S1 + g * S1 * exp(-t / tau);
  } else if (m->slack == DEAP_SLACK_CUT) {
    double u = (u1 - S1) * exp(-(t - cy->t1) / tau);
    if (t > cy->t2) u += c * tau * -expm1(-(t - cy->t2) / tau);
    sigma = fmax(g_inf * se + g * u, 0.0);
  } else {
    const double up = -g_inf * (S1 - u1), rate = g_inf / tau;
    /* reload time: c (tr - t2) = F(tr), F(t) = -g up e^{-rate (t - t1)} / g_inf */
    double lo = cy->t2, hi = cy->t_end + 100.0;
    for (int it = 0; it < 200; it++) {
      const double mid = 0.5 * (lo + hi);
      if (c * (mid - cy->t2) < -g * up * exp(-rate * (mid - cy->t1)) / g_inf) lo = mid; else hi = mid;
    }
    const double tr = 0.5 * (lo + hi);
    if (t <= tr) return 0.0;
    const double ur = up * exp(-rate * (tr - cy->t1));
    const double u = ur * exp(-(t - tr) / tau) + c * tau * -expm1(-(t - tr) / tau);
    sigma = g_inf * se + g * u;
  }
  return m->formulation == DEAP_FORM_QLV_CAUCHY ? sigma / l : sigma;
}

static void test_slack_cycle_closed_form(void **state) {
  (void)state;
  static double time[NMAX], stretch[NMAX], P[NMAX];
  const double g[1] = {0.6}, tau[1] = {1.0};
  const cycle cy = {.l1 = 2.0, .t1 = 1.5, .t2 = 2.0, .t_end = 5.0, .c = 2.0e4, .dt = 1e-3};
  for (int form = 0; form < 2; form++) {
    double reload_gap = 0; /* largest |film - cut| after the reload, Pa */
    for (int sl = DEAP_SLACK_CUT; sl <= DEAP_SLACK_FILM; sl++) {
      deap_material m = material(1, g, tau, (deap_formulation)form, (deap_slack)sl);
      const size_t n = cycle_history(&m, DEAP_MODE_UNIAXIAL, &cy, time, stretch);
      assert_true(n < NMAX);
      assert_int_equal(deap_qlv_stress(&m, DEAP_MODE_UNIAXIAL, time, stretch, n, P, NULL), 0);
      const double S1 = driver(&m, DEAP_MODE_UNIAXIAL, cy.l1);
      const double peak = S1;
      size_t n_slack = 0;
      for (size_t i = 0; i < n; i++) {
        const double ref = cycle_closed_form(&m, &cy, S1, time[i], stretch[i]);
        if (!(fabs(P[i] - ref) <= 2e-5 * peak))
          fail_msg("%s, %s, t=%.6g: P %.10g vs closed form %.10g (%.3g of the peak)",
                   deap_formulation_name(m.formulation), deap_slack_name(m.slack), time[i], P[i],
                   ref, fabs(P[i] - ref) / peak);
        n_slack += P[i] == 0.0;
        if (sl == DEAP_SLACK_FILM) {
          deap_material mc = m;
          mc.slack = DEAP_SLACK_CUT;
          reload_gap = fmax(reload_gap, fabs(ref - cycle_closed_form(&mc, &cy, S1, time[i], stretch[i])));
        }
      }
      assert_true(n_slack > 100);
    }
    /* where the film reloads after going slack the two models differ: a test that can tell them
     * apart (here by more than 5 % of the peak) */
    const deap_material m = material(1, g, tau, (deap_formulation)form, DEAP_SLACK_FILM);
    if (!(reload_gap > 0.05 * driver(&m, DEAP_MODE_UNIAXIAL, cy.l1)))
      fail_msg("film and cut differ by only %.3g Pa after the reload", reload_gap);
  }
}

/* ---------------------------------------------------------------------------------------------
 * Jacobians and consistency. */

/* Triangle cycles 1 -> 2.6 -> 1, twice, at 0.8 1/s with a 1 s rest at 1 between (slack at the end
 * of each unloading, taken up again on the reload). */
static size_t slack_cycles(double *time, double *stretch) {
  size_t n = 0;
  const double dt = 0.01, rate = 0.8, half = 1.6 / rate;
  for (int c = 0; c < 2; c++) {
    const double t0 = c * (2 * half + 1.0);
    for (double s = 0; s < 2 * half + 1.0 - 0.5 * dt; s += dt) {
      time[n] = t0 + s;
      stretch[n++] = s <= half ? 1.0 + rate * s : s <= 2 * half ? 1.0 + rate * (2 * half - s) : 1.0;
    }
  }
  return n;
}

static double get_param(const deap_material *m, size_t p) {
  if (p < 3) return p == 0 ? m->C10 : p == 1 ? m->C20 : m->C30;
  return (p - 3) % 2 == 0 ? m->g[(p - 3) / 2] : m->tau[(p - 3) / 2];
}

static void set_param(deap_material *m, size_t p, double v) {
  if (p == 0) m->C10 = v;
  else if (p == 1) m->C20 = v;
  else if (p == 2) m->C30 = v;
  else if ((p - 3) % 2 == 0) m->g[(p - 3) / 2] = v;
  else m->tau[(p - 3) / 2] = v;
}

/* Central differences with a small relative step (the model is smooth there as long as no row
 * changes its slack state, which the check asserts). */
static void check_film_jacobian(const deap_material *m, const double *time, const double *stretch,
                                size_t n) {
  const size_t np = deap_material_n_params(m);
  double *jac = malloc(n * np * sizeof *jac), *P = malloc(n * sizeof *P);
  double *Pp = malloc(n * sizeof *Pp), *Pm = malloc(n * sizeof *Pm);
  assert_true(jac && P && Pp && Pm);
  assert_int_equal(deap_qlv_stress(m, DEAP_MODE_UNIAXIAL, time, stretch, n, P, jac), 0);
  size_t n_slack = 0;
  for (size_t i = 0; i < n; i++) n_slack += P[i] == 0.0;
  assert_true(n_slack > 20); /* the history does go slack */
  for (size_t p = 0; p < np; p++) {
    deap_material mp = *m, mm = *m;
    const double v = get_param(m, p), h = 1e-6 * (fabs(v) > 0 ? fabs(v) : 1.0);
    set_param(&mp, p, v + h);
    set_param(&mm, p, v - h);
    assert_int_equal(deap_qlv_stress(&mp, DEAP_MODE_UNIAXIAL, time, stretch, n, Pp, NULL), 0);
    assert_int_equal(deap_qlv_stress(&mm, DEAP_MODE_UNIAXIAL, time, stretch, n, Pm, NULL), 0);
    double scale = 0, worst = 0;
    size_t wi = 0;
    for (size_t i = 0; i < n; i++) {
      if ((Pp[i] == 0.0) != (P[i] == 0.0) || (Pm[i] == 0.0) != (P[i] == 0.0))
        fail_msg("%s/%s param %zu: row %zu changes its slack state under a 1e-6 step",
                 deap_formulation_name(m->formulation), deap_slack_name(m->slack), p, i);
      scale = fmax(scale, fabs(Pp[i] - Pm[i]) / (2 * h));
    }
    for (size_t i = 0; i < n; i++) {
      const double e = fabs(jac[i * np + p] - (Pp[i] - Pm[i]) / (2 * h));
      if (e > worst) worst = e, wi = i;
    }
    if (!(worst <= 1e-6 * scale) || !(scale > 0))
      fail_msg("%s/%s param %zu row %zu: analytic %.12g vs central difference %.12g (scale %.3g)",
               deap_formulation_name(m->formulation), deap_slack_name(m->slack), p, wi,
               jac[wi * np + p], (Pp[wi] - Pm[wi]) / (2 * h), scale);
  }
  free(jac);
  free(P);
  free(Pp);
  free(Pm);
}

static void test_slack_jacobian_vs_central_differences(void **state) {
  (void)state;
  static double time[NMAX], stretch[NMAX];
  const size_t n = slack_cycles(time, stretch);
  const double g3[3] = {0.25, 0.3, 0.2}, tau3[3] = {0.1, 1.0, 8.0};
  const double g1[1] = {0.5}, tau1[1] = {2.0};
  for (int form = 0; form < 2; form++)
    for (int sl = DEAP_SLACK_CUT; sl <= DEAP_SLACK_FILM; sl++) {
      deap_material m3 = material(3, g3, tau3, (deap_formulation)form, (deap_slack)sl);
      check_film_jacobian(&m3, time, stretch, n);
      deap_material m1 = material(1, g1, tau1, (deap_formulation)form, (deap_slack)sl);
      check_film_jacobian(&m1, time, stretch, n);
    }
}

/* Until the first slack row the film is the plain model (stress and Jacobian), and a history
 * that never goes slack gives the plain model exactly; the slack models never compress. */
static void test_slack_matches_plain_model_while_taut(void **state) {
  (void)state;
  static double time[NMAX], stretch[NMAX], P0[NMAX], P1[NMAX], J0[NMAX * 9], J1[NMAX * 9];
  const size_t n = slack_cycles(time, stretch);
  const double g[3] = {0.25, 0.3, 0.2}, tau[3] = {0.1, 1.0, 8.0};
  for (int form = 0; form < 2; form++)
    for (int sl = DEAP_SLACK_CUT; sl <= DEAP_SLACK_FILM; sl++) {
      deap_material m0 = material(3, g, tau, (deap_formulation)form, DEAP_SLACK_NONE);
      deap_material m1 = m0;
      m1.slack = (deap_slack)sl;
      assert_int_equal(deap_qlv_stress(&m0, DEAP_MODE_UNIAXIAL, time, stretch, n, P0, J0), 0);
      assert_int_equal(deap_qlv_stress(&m1, DEAP_MODE_UNIAXIAL, time, stretch, n, P1, J1), 0);
      size_t first = 0;
      while (first < n && P0[first] >= 0.0) first++;
      assert_true(first > 10 && first < n);
      double peak = 0;
      for (size_t i = 0; i < n; i++) peak = fmax(peak, fabs(P0[i]));
      for (size_t i = 0; i < first; i++) {
        if (!(fabs(P1[i] - P0[i]) <= 1e-12 * peak))
          fail_msg("row %zu before the first slack row: %.17g vs %.17g", i, P1[i], P0[i]);
        for (size_t p = 0; p < 9; p++)
          if (!(fabs(J1[i * 9 + p] - J0[i * 9 + p]) <= 1e-11 * (fabs(J0[i * 9 + p]) + 1.0)))
            fail_msg("row %zu param %zu: %.17g vs %.17g", i, p, J1[i * 9 + p], J0[i * 9 + p]);
      }
      for (size_t i = 0; i < n; i++) assert_true(P1[i] >= 0.0);
      /* ramp and hold: never slack, identical */
      const size_t nh = 300;
      for (size_t i = 0; i < nh; i++) {
        time[i] = 0.02 * (double)i;
        stretch[i] = 1.0 + 1.5 * fmin(time[i], 1.0);
      }
      assert_int_equal(deap_qlv_stress(&m0, DEAP_MODE_UNIAXIAL, time, stretch, nh, P0, NULL), 0);
      assert_int_equal(deap_qlv_stress(&m1, DEAP_MODE_UNIAXIAL, time, stretch, nh, P1, NULL), 0);
      for (size_t i = 0; i < nh; i++) assert_true(P1[i] == P0[i]);
      slack_cycles(time, stretch);
    }
}

static void test_names_and_errors(void **state) {
  (void)state;
  for (int s = 0; s < 3; s++) {
    deap_slack back;
    assert_int_equal(deap_slack_parse(deap_slack_name((deap_slack)s), &back), 0);
    assert_int_equal((int)back, s);
  }
  for (int f = 0; f < 2; f++) {
    deap_formulation back;
    assert_int_equal(deap_formulation_parse(deap_formulation_name((deap_formulation)f), &back), 0);
    assert_int_equal((int)back, f);
  }
  deap_slack s;
  deap_formulation f;
  assert_int_equal(deap_slack_parse("slack", &s), DEAP_EINVAL);
  assert_int_equal(deap_slack_parse(NULL, &s), DEAP_EINVAL);
  assert_int_equal(deap_formulation_parse("kirchhoff", &f), DEAP_EINVAL);
  assert_null(deap_slack_name((deap_slack)3));
  assert_null(deap_formulation_name((deap_formulation)2));
  const double g[1] = {0.5}, tau[1] = {1.0}, time[2] = {0, 1}, stretch[2] = {1, 2};
  double P[2];
  deap_material m = material(1, g, tau, DEAP_FORM_QLV_NOMINAL, (deap_slack)7);
  assert_int_equal(deap_qlv_stress(&m, DEAP_MODE_UNIAXIAL, time, stretch, 2, P, NULL), DEAP_EINVAL);
  m.slack = DEAP_SLACK_FILM;
  m.formulation = (deap_formulation)5;
  assert_int_equal(deap_qlv_stress(&m, DEAP_MODE_UNIAXIAL, time, stretch, 2, P, NULL), DEAP_EINVAL);
}


/* ---------------------------------------------------------------------------------------------
 * Fits. */

/* Two load-unload cycles to stretch 3 at 0.05 1/s: the first unloading ends slack and the second
 * loading starts with the film still slack, so film and cut differ where the grip takes the film
 * up again. */
static const deap_material slack_truth = {.C10 = 3e4, .C20 = -200, .C30 = 5, .n_prony = 2,
                                          .g = {0.4, 0.2}, .tau = {20.0, 120.0},
                                          .slack = DEAP_SLACK_FILM};

static deap_synth_options slack_cycle_protocol(void) {
  deap_synth_options o = deap_synth_default_options();
  o.protocol = DEAP_PROTO_CYCLIC;
  o.stretch_max = 3.0;
  o.rate = 0.05;
  o.n_cycles = 2;
  o.n_points = 800;
  return o;
}

static double worst_param_error(const deap_params *p, const deap_material *m) {
  const double got[7] = {p->material.C10, p->material.C20, p->material.C30, p->material.g[0],
                         p->material.tau[0], p->material.g[1], p->material.tau[1]};
  const double want[7] = {m->C10, m->C20, m->C30, m->g[0], m->tau[0], m->g[1], m->tau[1]};
  double worst = 0;
  for (int i = 0; i < 7; i++) worst = fmax(worst, tu_relerr(got[i], want[i]));
  return worst;
}

/* The must-show: the film model recovers a synthetic cycle with slack phases exactly
 * (noise free) and the plain cut does not, through the library and through `deapfit synth` and
 * `deapfit fit` with the same model. */
static void test_fit_recovers_slack_cycle(void **state) {
  (void)state;
  const deap_synth_options o = slack_cycle_protocol();
  deap_record *rec = NULL;
  deap_error err;
  assert_int_equal(deap_synth(&slack_truth, &o, &rec, &err), 0);
  size_t n_slack = 0;
  for (size_t i = 0; i < rec->n; i++) n_slack += rec->stress[i] == 0.0;
  assert_true(n_slack > 20);
  const deap_record *rs[1] = {rec};
  deap_params *p = malloc(sizeof *p);
  double worst[3];
  for (int sl = DEAP_SLACK_CUT; sl <= DEAP_SLACK_FILM; sl++) {
    deap_fit_options fo = deap_fit_default_options();
    fo.prony_terms = 2;
    fo.slack = (deap_slack)sl;
    const int rc = deap_fit(rs, 1, &fo, p, &err);
    assert_true(rc == 0 || rc == DEAP_ENOCONV);
    worst[sl] = worst_param_error(p, &slack_truth);
    printf("slack %-4s: worst parameter error %.3g, RMS %.4g Pa\n", deap_slack_name((deap_slack)sl),
           worst[sl], p->rms_Pa);
    assert_int_equal(p->material.slack, sl);
  }
  if (!(worst[DEAP_SLACK_FILM] <= 1e-6)) fail_msg("film fit: worst parameter error %.3g", worst[DEAP_SLACK_FILM]);
  if (!(worst[DEAP_SLACK_CUT] > 1e-3)) fail_msg("cut fit recovers the film's data too (%.3g)", worst[DEAP_SLACK_CUT]);

  /* the command line: the truth as a parameter file, `deapfit synth`, `deapfit fit` (default
   * slack: film) */
  char *dir = tu_tempdir(), cmd[4096], out[8192], path[512], csv[512], fitted[512];
  deap_params_init(p);
  p->material = slack_truth;
  p->material.slack = DEAP_SLACK_NONE; /* overridden by --slack below */
  snprintf(path, sizeof path, "%s/truth.json", dir);
  snprintf(csv, sizeof csv, "%s/cycle.csv", dir);
  snprintf(fitted, sizeof fitted, "%s/fit.json", dir);
  assert_int_equal(deap_params_write(path, p, 1, &err), 0);
  snprintf(cmd, sizeof cmd, "%s synth %s --slack film --protocol cyclic --stretch-max 3 --rate 0.05 "
           "--cycles 2 --points 800 -o %s", DEAP_CLI, path, csv);
  if (tu_run(cmd, out, sizeof out)) fail_msg("%s\n%s", cmd, out);
  snprintf(cmd, sizeof cmd, "%s fit --tensile %s --prony-terms 2 -o %s", DEAP_CLI, csv, fitted);
  if (tu_run(cmd, out, sizeof out)) fail_msg("%s\n%s", cmd, out);
  assert_non_null(strstr(out, "slack film"));
  assert_int_equal(deap_params_read(fitted, p, &err), 0);
  assert_int_equal(p->material.slack, DEAP_SLACK_FILM);
  if (!(worst_param_error(p, &slack_truth) <= 1e-6))
    fail_msg("CLI film fit: worst parameter error %.3g", worst_param_error(p, &slack_truth));
  tu_rmtree(dir);
  free(dir);
  free(p);
  deap_record_free(rec);
}

/* The must-show on the shared VHB 4910 files: Yeoh + 3 Prony terms fitted to relaxation
 * tests predict loading-unloading curves at other rates (0.01-0.05 1/s against the relaxation
 * ramp's 0.25 1/s) and stretches with a worst RMS under 4 % of the peak with the default model
 * (slack film); without slack they are off by 6-10 %. `check` curves (the first ones of the list)
 * are asserted, all 8 are printed, with both formulations' fit cost and prediction errors when
 * `both_forms` (otherwise, and in the sanitizer build, the default model only, without the folds). */
static const char *const shared_curves[8] = {"0d01_2d0", "0d03_2d5", "0d05_2d5_2", "0d01_1d5",
                                             "0d03_1d5_1", "0d03_2d0_1", "0d05_1d5_1", "0d05_2d0"};

static deap_record *shared_record(const char *dir, const char *name, deap_test_kind kind) {
  char rel[160], buf[1024];
  deap_read_options ro = deap_read_default_options();
  ro.gauge_length_m = 80e-3; /* the publisher's geometry (../shared/data/README.md) */
  ro.area_m2 = 22e-6;
  ro.kind = kind;
  deap_record *r = NULL;
  deap_error err;
  snprintf(rel, sizeof rel, "vhb4910-zhao/%s/%s.csv", dir, name);
  if (deap_record_read(tu_shared_data(rel, buf, sizeof buf), &ro, &r, &err)) fail_msg("%s", err.message);
  return r;
}

static void relaxation_predicts_curves(const char *const *relax, int n_relax, int check, int both_forms) {
  char buf[1024];
  if (!tu_shared_data("vhb4910-zhao/single-step-relaxation/1d5.csv", buf, sizeof buf)) {
    skip(); /* ../shared/data is absent (a user's clone): nothing to check */
    return;
  }
  deap_record *R[5] = {NULL}, *U[8] = {NULL};
  deap_error err;
  for (int i = 0; i < n_relax; i++) R[i] = shared_record("single-step-relaxation", relax[i], DEAP_TEST_RELAXATION);
  for (int i = 0; i < 8; i++) U[i] = shared_record("uniaxial-loading-unloading", shared_curves[i], DEAP_TEST_TENSILE);
  deap_params *p = malloc(sizeof *p);
  const int forms = both_forms && !tu_sanitized() ? 2 : 1;
  for (int form = 0; form < forms; form++) {
    deap_fit_options fo = deap_fit_default_options();
    fo.formulation = (deap_formulation)form;
    fo.prony_terms = 3; /* as in the check */
    if (forms == 1) fo.prediction_error = 0;
    if (tu_sanitized()) fo.max_rows_per_file = 800; /* memory checks; the bound on every row */
    const int rc = deap_fit((const deap_record *const *)R, (size_t)n_relax, &fo, p, &err);
    if (rc) fail_msg("fit (%s): %s", deap_formulation_name(fo.formulation), err.message);
    printf("%d relaxation files, %s QLV: fit cost %.6g, RMS %.4g kPa; leave-one-file-out worst %.2f%%\n",
           n_relax, deap_formulation_name(fo.formulation), p->cost, p->rms_Pa / 1e3, p->prediction_error.worst_pct);
    double worst = 0;
    for (int i = 0; i < 8; i++) {
      double pct[3];
      for (int s = 0; s < 3; s++) {
        deap_material m = p->material;
        m.slack = (deap_slack)s;
        assert_int_equal(deap_predict_record(&m, U[i], NULL, NULL, &pct[s]), 0);
      }
      printf("  %-11s peak stretch %.3f: RMS %% of peak  none %5.2f  cut %5.2f  film %5.2f\n", shared_curves[i],
             U[i]->peak_stretch, pct[0], pct[1], pct[2]);
      if (i < check) worst = fmax(worst, pct[DEAP_SLACK_FILM]);
      if (i < check && form == DEAP_FORM_QLV_NOMINAL) assert_true(pct[DEAP_SLACK_NONE] > 5.0);
    }
    printf("  worst of the %d checked curves, default model: %.2f%%\n", check, worst);
    const int bound = !tu_sanitized() || n_relax == 3; /* five files on 800 rows: 4.83 % */
    if (bound && form == DEAP_FORM_QLV_NOMINAL && !(worst < 4.0)) fail_msg("worst RMS prediction %.2f%% of peak >= 4%%", worst);
  }
  free(p);
  for (int i = 0; i < n_relax; i++) deap_record_free(R[i]);
  for (int i = 0; i < 8; i++) deap_record_free(U[i]);
}

/* The configuration: the relaxation tests at stretch 1.5, 2 and 3 (the range of the
 * loading-unloading tests) and the curve with the largest stretch at each rate (2.99 % worst; the
 * other five curves reach 4.29 % at 0d05_1d5_1, printed, not asserted). */
static void test_three_relaxation_files_predict_largest_curves(void **state) {
  (void)state;
  static const char *const relax[3] = {"1d5", "2d0", "3d0"};
  relaxation_predicts_curves(relax, 3, 3, 1);
}

/* Every relaxation test of the set (stretch 1.5 to 6) predicts every loading-unloading curve of
 * the set under 4 % (3.62 % worst, 0d01_1d5; the Cauchy formulation: 8.07 %, printed by
 * `deapfit fit --compare-formulations`). */
static void test_all_relaxation_files_predict_every_curve(void **state) {
  (void)state;
  static const char *const relax[5] = {"1d5", "2d0", "3d0", "4d0", "6d0"};
  relaxation_predicts_curves(relax, 5, 8, 0);
}

/* The command line: predict's table, JSON and CSV with the file's slack model and --slack; fit's
 * --slack, --tension-only (alias of cut), --formulation, the prediction error and its opt-out;
 * bad values exit 2 naming the option. */
static void test_cli_options(void **state) {
  (void)state;
  char *dir = tu_tempdir(), cmd[4096], out[16384], truth[512], csv[512], csv2[512], fit[512], pred[512];
  deap_params *p = malloc(sizeof *p);
  deap_error err;
  deap_params_init(p);
  p->material = slack_truth;
  snprintf(truth, sizeof truth, "%s/truth.json", dir);
  snprintf(csv, sizeof csv, "%s/cycle.csv", dir);
  snprintf(csv2, sizeof csv2, "%s/relax.csv", dir);
  snprintf(fit, sizeof fit, "%s/fit.json", dir);
  snprintf(pred, sizeof pred, "%s/pred.csv", dir);
  assert_int_equal(deap_params_write(truth, p, 1, &err), 0);
  snprintf(cmd, sizeof cmd, "%s synth %s --protocol cyclic --cycles 2 --points 400 -o %s && %s synth %s "
           "--protocol relaxation --points 400 --hold-time 300 -o %s", DEAP_CLI, truth, csv, DEAP_CLI, truth, csv2);
  if (tu_run(cmd, out, sizeof out)) fail_msg("%s\n%s", cmd, out);
  /* predict: the file's model (film) reproduces its own synthetic data; --slack none does not */
  snprintf(cmd, sizeof cmd, "%s predict %s --tensile %s --json -o %s", DEAP_CLI, truth, csv, pred);
  if (tu_run(cmd, out, sizeof out)) fail_msg("%s\n%s", cmd, out);
  assert_non_null(strstr(out, "\"slack\": \"film\""));
  assert_non_null(strstr(out, "\"rms_pct_by_slack\""));
  double rms = NAN;
  const char *k = strstr(out, "\"rms_pct\": ");
  assert_non_null(k);
  rms = strtod(k + 11, NULL);
  assert_true(rms < 1e-6);
  FILE *f = fopen(pred, "r");
  assert_non_null(f);
  char line[512];
  assert_non_null(fgets(line, sizeof line, f));
  assert_non_null(strstr(line, "predicted stress [Pa]"));
  size_t zeros = 0, rows = 0;
  while (fgets(line, sizeof line, f)) {
    rows++;
    const char *last = strrchr(line, ',');
    zeros += strtod(last + 1, NULL) == 0.0;
  }
  fclose(f);
  assert_int_equal(rows, 400);
  assert_true(zeros > 10); /* the slack rows: the CSV holds the slack model's prediction */
  snprintf(cmd, sizeof cmd, "%s predict %s --tensile %s --slack none --json", DEAP_CLI, truth, csv);
  if (tu_run(cmd, out, sizeof out)) fail_msg("%s\n%s", cmd, out);
  k = strstr(out, "\"rms_pct\": ");
  assert_true(k && strtod(k + 11, NULL) > 1.0);
  /* fit: the prediction error table and key, and the opt-out */
  snprintf(cmd, sizeof cmd, "%s fit --tensile %s --relax %s --prony-terms 2 -o %s --force", DEAP_CLI, csv, csv2, fit);
  if (tu_run(cmd, out, sizeof out)) fail_msg("%s\n%s", cmd, out);
  assert_non_null(strstr(out, "Prediction error (leave-one-file-out"));
  assert_int_equal(deap_params_read(fit, p, &err), 0);
  assert_string_equal(p->prediction_error.method, ""); /* not read back: the report's */
  assert_int_equal(p->material.slack, DEAP_SLACK_FILM);
  snprintf(cmd, sizeof cmd, "%s fit --tensile %s --relax %s --prony-terms 2 --no-prediction-error "
           "--tension-only --formulation cauchy --json", DEAP_CLI, csv, csv2);
  if (tu_run(cmd, out, sizeof out)) fail_msg("%s\n%s", cmd, out);
  assert_null(strstr(out, "prediction_error"));
  assert_non_null(strstr(out, "\"slack\": \"cut\""));
  assert_non_null(strstr(out, "\"formulation\": \"cauchy\""));
  static const char *bad[][2] = {{"fit --slack taut", "--slack expects film, cut or none"},
                                 {"fit --formulation pk2", "--formulation expects nominal or cauchy"},
                                 {"fit --criterion loo", "--criterion expects aicc, bic or cv"},
                                 {"predict --slack x", "--slack expects film, cut or none"},
                                 {"synth --slack x", "--slack expects film, cut or none"}};
  for (size_t i = 0; i < sizeof bad / sizeof *bad; i++) {
    snprintf(cmd, sizeof cmd, "%s %s --tensile %s -o %s/x.json %s", DEAP_CLI, bad[i][0], csv, dir, truth);
    const int rc = tu_run(cmd, out, sizeof out);
    if (rc != 2 || !strstr(out, bad[i][1])) fail_msg("%s: exit %d, output %s", cmd, rc, out);
  }
  tu_rmtree(dir);
  free(dir);
  free(p);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_cauchy_step_equals_nominal),
      cmocka_unit_test(test_cauchy_ramp_closed_form),
      cmocka_unit_test(test_cauchy_stretch_ramp_quadrature),
      cmocka_unit_test(test_cauchy_small_strain),
      cmocka_unit_test(test_slack_cycle_closed_form),
      cmocka_unit_test(test_slack_jacobian_vs_central_differences),
      cmocka_unit_test(test_slack_matches_plain_model_while_taut),
      cmocka_unit_test(test_names_and_errors),
      cmocka_unit_test(test_fit_recovers_slack_cycle),
      cmocka_unit_test(test_cli_options),
      cmocka_unit_test(test_three_relaxation_files_predict_largest_curves),
      cmocka_unit_test(test_all_relaxation_files_predict_every_curve),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
