/* The axisymmetric frame (src/annulus.c) against independent oracles: mesh convergence at the
 * rate of linear elements, the invariance of a cycle under a uniform pre-stress (frozen relaxation
 * against the instantaneous elastic law), the limits with no annulus, a very compliant annulus
 * (a free film: a 1-D root of P_biax(l) = e0 er V^2 l^3 / H0^2) and small voltages (the
 * linearised pre-stressed annulus u = a R + b / R in closed form), a uniform stretch of the edge
 * keeping the film uniform, and the energy balance of a viscoelastic cycle. */
#include "testutil.h"
#include "annulus.h"
#include "deapfit/sim.h"
#include "sim_result_internal.h"

#include <jansson.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#ifndef M_PI
#define M_PI 3.14159265358979323846
#endif

/* Illustrative VHB-like constants near a 3-term fit of the shared relaxation files (not
 * literature; the tests need a stiffening Yeoh law and three time scales, not these values). */
static const double YEOH[3] = {6.3e4, -727, 11.2};
static const double G3[3] = {0.674, 0.148, 0.0706}, TAU3[3] = {0.70, 15.0, 222};

static double pe_biax(const double C[3], double l, double *dpe) {
  return deap_yeoh_stress(DEAP_MODE_EQUIBIAXIAL, C, l, NULL, dpe);
}

static deap__annulus_law law_elastic(double s_el) {
  deap__annulus_law L = {.C = {YEOH[0], YEOH[1], YEOH[2]}, .s_el = s_el, .P_off = 0, .nk = 0};
  return L;
}

static deap__annulus_law law_visco(void) {
  deap__annulus_law L = law_elastic(1 - G3[0] - G3[1] - G3[2]);
  L.nk = 3;
  for (int k = 0; k < 3; k++) L.g[k] = G3[k], L.tau[k] = TAU3[k];
  return L;
}

/* The paper's experiment: 1 cm^2 electrode at lp = 4, 63 um there, window area ratio r. */
static deap__annulus_geom geom_paper(double r, int n) {
  const double lp = 4, L0 = 0.01 / lp, A = L0 / sqrt(M_PI);
  return (deap__annulus_geom){.A = A, .B = A / sqrt(r), .H0 = 63e-6 * lp * lp,
                              .eps = DEAP_EPSILON0 * 4.7, .stretch0 = lp, .passive_scale = 1,
                              .n_elements = n};
}

static deap__annulus *make(const deap__annulus_law *L, const deap__annulus_geom *g) {
  deap__annulus *a = NULL;
  deap_error e;
  const int rc = deap__annulus_create(L, g, &a, &e);
  if (rc) fail_msg("create: %s", e.message);
  return a;
}

static void step(deap__annulus *a, double dt, double V, double lo) {
  deap_error e;
  const int rc = deap__annulus_step(a, dt, V, lo, &e);
  if (rc) fail_msg("step (dt %g, V %g, lo %g): %s", dt, V, lo, e.message);
}

static double smooth(double u) { return u * u * u * (10 + u * (-15 + 6 * u)); }

typedef struct cycle {
  double Cmax, Cmin, converted, W_in, W_es, dE, W_branch;
} cycle;

/* The cycle of the experiment scene as src/sim.c runs it quasi-statically: the voltage ramps
 * 0 -> Vact (smoothstep) over T, then Vh for T, then 0 for T, n steps each; edge fixed. */
static cycle run_cycle(const deap__annulus_law *L, const deap__annulus_geom *g, double Vact,
                       double Vh, double T, int n) {
  deap__annulus *a = make(L, g);
  deap__annulus_out o;
  deap__annulus_get(a, &o);
  const double E0 = o.elastic_J;
  cycle c = {0};
  const double dt = T / n;
  for (int i = 1; i <= n; i++) step(a, dt, Vact * smooth((double)i / n), g->stretch0);
  deap__annulus_get(a, &o);
  c.Cmax = o.capacitance_F;
  const double Wes0 = o.es_work_J;
  for (int i = 1; i <= n; i++) step(a, dt, Vh, g->stretch0);
  deap__annulus_get(a, &o);
  c.Cmin = o.capacitance_F;
  c.converted = -(o.es_work_J - Wes0) + 0.25 * (Vact * Vact - Vh * Vh) * 0; /* see below */
  /* the conversion at the source voltage Vh: 1/2 (Cmax - Cmin) Vh^2 (the work of the
   * electrostatic forces over the first step mixes Vact and Vh) */
  c.converted = 0.5 * (c.Cmax - c.Cmin) * Vh * Vh;
  for (int i = 1; i <= n; i++) step(a, dt, 0, g->stretch0);
  deap__annulus_get(a, &o);
  c.W_in = o.boundary_work_J;
  c.W_es = o.es_work_J;
  c.dE = o.elastic_J - E0;
  c.W_branch = o.branch_work_J;
  deap__annulus_free(a);
  return c;
}

/* Capacitance at 4 kV (elastic, instantaneous law) on n elements. */
static double cap_static(int n, double r) {
  deap__annulus_law L = law_elastic(1);
  deap__annulus_geom g = geom_paper(r, n);
  deap__annulus *a = make(&L, &g);
  for (int i = 1; i <= 8; i++) step(a, 0, 4000.0 * i / 8, g.stretch0);
  deap__annulus_out o;
  deap__annulus_get(a, &o);
  deap__annulus_free(a);
  return o.capacitance_F;
}

/* (a) errors fall by 4 per halving of the elements (second order); the default mesh is within
 * 1e-4 of the extrapolated limit. */
static void test_mesh_convergence(void **state) {
  (void)state;
  const int n[] = {8, 16, 32, 64, 128};
  double C[5];
  for (int i = 0; i < 5; i++) C[i] = cap_static(n[i], 0.25);
  const double Cinf = C[4] + (C[4] - C[3]) / 3; /* Richardson, order 2 */
  for (int i = 0; i < 3; i++) {
    const double e0 = fabs(C[i] - Cinf), e1 = fabs(C[i + 1] - Cinf);
    const double order = log2(e0 / e1);
    if (!(order > 1.8 && order < 2.2)) fail_msg("n %d -> %d: observed order %.3f (2 expected)", n[i], n[i + 1], order);
  }
  const double Cdef = cap_static(0, 0.25);
  if (!(fabs(Cdef / Cinf - 1) < 1e-4))
    fail_msg("default mesh: C %.9g pF vs limit %.9g pF (rel %.2e >= 1e-4)", Cdef * 1e12, Cinf * 1e12, fabs(Cdef / Cinf - 1));
  /* and the electrode moved: the check is not on a trivial solution */
  assert_true(Cdef > 1.05 * cap_static(0, 0.999999));
}

/* (b) A uniform isotropic nominal pre-stress is self-equilibrated inside a fixed edge: freezing
 * the relaxation (P = Pe - sum g_k Pe(lp)) and the instantaneous elastic law (P = Pe) give the
 * same cycle. */
static void test_frozen_equals_instantaneous(void **state) {
  (void)state;
  const deap__annulus_geom g = geom_paper(0.25, 0);
  deap__annulus_law inst = law_elastic(1), frozen = law_elastic(1);
  const double gsum = G3[0] + G3[1] + G3[2];
  frozen.P_off = -gsum * pe_biax(YEOH, g.stretch0, NULL);
  const cycle a = run_cycle(&inst, &g, 4000, 2000, 1, 16);
  const cycle b = run_cycle(&frozen, &g, 4000, 2000, 1, 16);
  TU_ASSERT_REL(b.Cmax, a.Cmax, 1e-10, "Cmax frozen vs instantaneous");
  TU_ASSERT_REL(b.Cmin, a.Cmin, 1e-10, "Cmin frozen vs instantaneous");
  TU_ASSERT_REL(b.converted, a.converted, 1e-8, "energy frozen vs instantaneous");
  assert_true(a.Cmax > 1.05 * 66.0e-12); /* the electrode did expand */
}

/* (c) B = A: the electrode edge is the frame; l = lp at any voltage. */
static void test_no_annulus(void **state) {
  (void)state;
  deap__annulus_law L = law_visco();
  deap__annulus_geom g = geom_paper(1, 0);
  deap__annulus *a = make(&L, &g);
  step(a, 0.1, 4000, g.stretch0);
  deap__annulus_out o;
  deap__annulus_get(a, &o);
  TU_ASSERT_REL(o.stretch, g.stretch0, 1e-15, "electrode stretch without an annulus");
  const double C_lp = g.eps * M_PI * g.A * g.A * pow(g.stretch0, 4) / g.H0;
  TU_ASSERT_REL(o.capacitance_F, C_lp, 1e-14, "C(lp)");
  TU_ASSERT_REL(o.capacitance_F, 66.05e-12, 1e-3, "C(lp) of 1 cm^2 at 63 um, er 4.7 (model.md)");
  deap__annulus_free(a);
}

/* (c) A very compliant annulus (its constants x 1e-7): the electrode is a free film, in balance
 * where P_biax(l) = e0 er V^2 l^3 / H0^2 (bisection on the closed-form Yeoh stress, on the stable
 * branch below the free film's pull-in near l = 1.26 for this law). */
static void test_compliant_annulus_is_free_film(void **state) {
  (void)state;
  deap__annulus_law L = law_elastic(1);
  deap__annulus_geom g = geom_paper(0.25, 0);
  g.passive_scale = 1e-7;
  g.stretch0 = 1.3;
  const double V = 30e3;
  deap__annulus *a = make(&L, &g);
  for (int i = 0; i <= 30; i++) step(a, 0, V * i / 30, g.stretch0);
  deap__annulus_out o;
  deap__annulus_get(a, &o);
  double lo = 1.0001, hi = 1.2599;
  for (int it = 0; it < 200; it++) {
    const double mid = 0.5 * (lo + hi);
    const double f = pe_biax(YEOH, mid, NULL) - g.eps * V * V * pow(mid, 3) / (g.H0 * g.H0);
    if (f > 0) hi = mid;
    else lo = mid;
  }
  TU_ASSERT_REL(o.stretch, 0.5 * (lo + hi), 1e-5, "compliant annulus vs free film");
  assert_true(o.stretch > 1.05 && o.stretch < 1.25);
  deap__annulus_free(a);
}

/* (c) Small voltage, elastic film: the incremental problem about the uniform state is
 * u = a R + b / R (the incremental in-plane moduli of an equibiaxial state are isotropic), with
 * u(B) = 0 and K u'(A) + K_rt u(A)/A = Pe'(lp) u(A)/A - M: b = M / [Pe' (1/A^2 - 1/B^2) +
 * (K - K_rt)/A^2 + (K + K_rt)/B^2], l - lp = b (1/A^2 - 1/B^2). */
static void test_small_voltage_closed_form(void **state) {
  (void)state;
  deap__annulus_law L = law_elastic(1);
  const deap__annulus_geom g = geom_paper(0.25, 0);
  const double lp = g.stretch0, V = 100;
  deap__annulus *a = make(&L, &g);
  step(a, 0, V, lp);
  deap__annulus_out o;
  deap__annulus_get(a, &o);
  deap__annulus_free(a);
  /* moduli of s_r at (lp, lp) by the Yeoh closed forms: K + K_rt = Pe'(lp) (equibiaxial), and
   * K - K_rt from the planar (pure-shear-like) derivative d s_r / d lr - d s_r / d lt, taken by
   * central differences of the membrane stress written out here independently */
  double dpe;
  pe_biax(YEOH, lp, &dpe);
  const double h = 1e-5;
  double sr[2];
  for (int j = 0; j < 2; j++) {
    const double lr = lp + (j ? h : -h), lt = lp - (j ? h : -h);
    const double l3 = 1 / (lr * lt), I1 = lr * lr + lt * lt + l3 * l3, x = I1 - 3;
    const double wp = YEOH[0] + 2 * YEOH[1] * x + 3 * YEOH[2] * x * x;
    sr[j] = 2 * wp * (lr - l3 * l3 / lr);
  }
  const double KmKrt = (sr[1] - sr[0]) / (2 * h), KpKrt = dpe;
  const double M = g.eps * V * V * lp * lp * lp / (g.H0 * g.H0);
  const double iA2 = 1 / (g.A * g.A), iB2 = 1 / (g.B * g.B);
  const double b = M / (dpe * (iA2 - iB2) + KmKrt * iA2 + KpKrt * iB2);
  const double dl = b * (iA2 - iB2);
  /* the mesh error (second order, ~1e-5 at the default mesh) and the O(V^4) terms */
  TU_ASSERT_REL(o.stretch - lp, dl, 2e-4, "small-voltage stretch vs closed form");
}

/* (c) V = 0, outer edge moved uniformly with a viscoelastic film: the film stays uniform,
 * lr = lt = lo, every node at r = lo R. */
static void test_uniform_stays_uniform(void **state) {
  (void)state;
  deap__annulus_law L = law_visco();
  const deap__annulus_geom g = geom_paper(0.25, 12);
  deap__annulus *a = make(&L, &g);
  for (int i = 1; i <= 10; i++) step(a, 0.05, 0, g.stretch0 * (1 + 0.02 * i));
  for (int i = 1; i <= 10; i++) step(a, 0.3, 0, g.stretch0 * (1.2 - 0.03 * i));
  const double *R, *r;
  const int n = deap__annulus_nodes(a, &R, &r);
  const double lo = g.stretch0 * 0.9;
  for (int i = 0; i < n; i++)
    if (!(fabs(r[i] / (lo * R[i]) - 1) < 1e-11)) fail_msg("node %d: r/(lo R) - 1 = %.3g", i, r[i] / (lo * R[i]) - 1);
  deap__annulus_free(a);
}

/* (d) Energy balance of a viscoelastic cycle with boundary work: W_edge + W_electrostatic =
 * dE_elastic + W_branches, the residual shrinking at the trapezoid rule's rate (4 per halving). */
static double balance_residual(int n, double *scale) {
  deap__annulus_law L = law_visco();
  const deap__annulus_geom g = geom_paper(0.25, 16);
  deap__annulus *a = make(&L, &g);
  deap__annulus_out o;
  deap__annulus_get(a, &o);
  const double E0 = o.elastic_J;
  const double T = 1, dt = T / n;
  for (int i = 1; i <= n; i++) {
    const double u = smooth((double)i / n);
    step(a, dt, 3500 * u, g.stretch0 * (1 + 0.1 * u));
  }
  for (int i = 1; i <= n; i++) {
    const double u = smooth((double)i / n);
    step(a, dt, 3500 * (1 - u), g.stretch0 * (1.1 - 0.1 * u));
  }
  deap__annulus_get(a, &o);
  deap__annulus_free(a);
  *scale = fmax(fmax(fabs(o.boundary_work_J), fabs(o.es_work_J)), fabs(o.branch_work_J));
  return o.boundary_work_J + o.es_work_J - (o.elastic_J - E0) - o.branch_work_J;
}

static void test_energy_balance(void **state) {
  (void)state;
  double s1, s2;
  const double r1 = balance_residual(50, &s1), r2 = balance_residual(100, &s2);
  if (!(fabs(r2) < 1e-4 * s2)) fail_msg("residual %.3g J vs largest term %.3g J", r2, s2);
  if (!(fabs(r2) < 0.35 * fabs(r1))) fail_msg("residual %.3g -> %.3g J: not second order", r1, r2);
  assert_true(s2 > 1e-6); /* the terms are not trivially small */
}

/* Charge control reaches the voltage-controlled equilibrium at Q = C V, and at equilibrium the
 * annulus's pull equals the electrode's balance P - e0 er V^2 l^3 / H0^2 (traction match). */
static void test_charge_control_and_traction(void **state) {
  (void)state;
  deap__annulus_law L = law_elastic(1);
  const deap__annulus_geom g = geom_paper(0.25, 0);
  deap__annulus *a = make(&L, &g);
  for (int i = 1; i <= 4; i++) step(a, 0, 1000.0 * i, g.stretch0);
  deap__annulus_out ov;
  deap__annulus_get(a, &ov);
  deap__annulus_free(a);
  const double M = g.eps * 4000.0 * 4000.0 * pow(ov.stretch, 3) / (g.H0 * g.H0);
  TU_ASSERT_REL(ov.traction_Pa, ov.electrode_stress_Pa - M, 1e-9, "annulus pull vs electrode balance");
  const double Q = ov.capacitance_F * 4000.0;
  a = make(&L, &g);
  deap_error e;
  for (int i = 1; i <= 8; i++) {
    const int rc = deap__annulus_step_charge(a, 0, Q * i / 8, g.stretch0, &e);
    if (rc) fail_msg("charge step %d: %s", i, e.message);
  }
  deap__annulus_out oq;
  deap__annulus_get(a, &oq);
  deap__annulus_free(a);
  TU_ASSERT_REL(oq.stretch, ov.stretch, 1e-10, "charge-controlled vs voltage-controlled stretch");
  TU_ASSERT_REL(oq.voltage_V, 4000.0, 1e-9, "voltage at the charge Q = C V");
}

/* The interface stiffness (Schur complement of the tangent on r(A)) and dT/dl of the pull against
 * central differences of the pull itself, at a stretched state under voltage. */
static void test_interface_stiffness(void **state) {
  (void)state;
  deap__annulus_law L = law_elastic(0.8);
  L.P_off = -0.2 * pe_biax(YEOH, 4, NULL);
  const deap__annulus_geom g = geom_paper(0.25, 0);
  deap__annulus *a = make(&L, &g);
  for (int i = 1; i <= 4; i++) step(a, 0, 1000.0 * i, g.stretch0);
  deap__annulus_out o;
  deap__annulus_get(a, &o);
  deap_error e;
  double T0, dT0, Tp, Tm;
  const double l = o.stretch, h = 1e-5;
  assert_int_equal(deap__annulus_pull(a, 0, 0, l, g.stretch0, &T0, &dT0, &e), 0);
  assert_int_equal(deap__annulus_pull(a, 0, 0, l + h, g.stretch0, &Tp, NULL, &e), 0);
  assert_int_equal(deap__annulus_pull(a, 0, 0, l - h, g.stretch0, &Tm, NULL, &e), 0);
  const double fd = (Tp - Tm) / (2 * h);
  TU_ASSERT_REL(T0, o.traction_Pa, 1e-9, "pull at the committed stretch vs the committed pull");
  TU_ASSERT_REL(dT0, fd, 1e-6, "dT/dl vs central differences");
  TU_ASSERT_REL(deap__annulus_interface_stiffness(a, L.s_el), -fd, 1e-6, "interface stiffness vs -dT/dl");
  assert_true(-fd > 0);
  deap__annulus_free(a);
}

/* ---------- the experiment scene through the simulator ---------- */

/* The 3-term fit of the 5 shared relaxation files as deapfit wrote it at this commit:
 *   deapfit fit --relax ../shared/data/vhb4910-zhao/single-step-relaxation/{1d5,2d0,3d0,4d0,6d0}.csv
 *     --gauge-length 80 --area 22 --prony-terms 3 -o relax3.json */
static deap_material fit_relax3(void) {
  return (deap_material){.C10 = 63176.837061978345, .C20 = -726.6309091425867,
                         .C30 = 11.247466573075844, .n_prony = 3,
                         .g = {0.6737931490204692, 0.14835923352262492, 0.07064498967884816},
                         .tau = {0.7003333333333333, 14.96741030437323, 222.07117194982433}};
}

/* The independent oracle on that material and datasets/scenes/paper-experiment-lp4.json:
 *   /usr/bin/python3 tools/annulus_oracle.py relax3.json datasets/scenes/paper-experiment-lp4.json
 *     --cells 100 --steps 64
 * (finite volumes on the strong form, uniform mesh in R, Richardson from 100 and 200 cells,
 * Newton with a banded finite-difference Jacobian; 64 time steps per phase as the simulator's
 * default qs_steps). The independent review of issue 9 measured 78.4 / 71.9 pF, 13.0 uJ and
 * 24.7 uJ on the paper's convention. */
static const double ORACLE_CMAX_F = 7.838303420385555e-11, ORACLE_CMIN_F = 7.190269077186125e-11;
static const double ORACLE_E_J = 1.2960686863988593e-05, ORACLE_PAPER_J = 2.465596453418726e-05;
static const double ORACLE_C_LP_F = 6.605505193676192e-11;

static void read_experiment(deap_scene *s) {
  char path[1024];
  snprintf(path, sizeof path, "%s/datasets/scenes/paper-experiment-lp4.json", DEAP_SOURCE_DIR);
  deap_error e;
  if (deap_scene_read(path, NULL, s, &e)) fail_msg("%s: %s", path, e.message);
}

/* Quasi-static, as the oracle: the equilibrium cycle. (The fidelity plan keeps inertia on this
 * scene since the jump at 4 -> 2 kV would ring undamped: no fitted term is fast enough to damp
 * the 1.2 ms period; the measured capacitances are equilibrium values.) */
static deap_sim_result simulate(const deap_material *m, const deap_scene *s) {
  deap_sim_options o = deap_sim_default_options();
  o.dynamics = DEAP_DYNAMICS_QUASI_STATIC;
  deap_sim_result r;
  deap_error e;
  if (deap_simulate(m, s, &o, &r, &e)) fail_msg("simulate: %s", e.message);
  return r;
}

/* The simulator's frame (default mesh, quasi-static) against the finite-volume oracle: the two
 * discretisations agree to their mesh errors (1e-5). */
static void test_experiment_vs_oracle(void **state) {
  (void)state;
  deap_scene s;
  read_experiment(&s);
  assert_true(fabs(s.area_ratio - 0.25) < 1e-12); /* 1 cm^2 in the 4 cm^2 window */
  const deap_material m = fit_relax3();
  const deap_sim_result r = simulate(&m, &s);
  TU_ASSERT_REL(r.capacitance_max_F, ORACLE_CMAX_F, 1e-4, "Cmax vs oracle");
  TU_ASSERT_REL(r.capacitance_min_F, ORACLE_CMIN_F, 1e-4, "Cmin vs oracle");
  TU_ASSERT_REL(r.energy_converted_J, ORACLE_E_J, 1e-3, "energy converted vs oracle");
  TU_ASSERT_REL(r.energy_paper_convention_J, ORACLE_PAPER_J, 1e-4, "paper convention vs oracle");
  /* the ledger closes with the snap at the 4 -> 2 kV drop booked (issue 9: 1e-6 of the largest) */
  const double big = fmax(fmax(fabs(r.actuation_energy_J), r.dissipated_J), r.snap_loss_J);
  if (!(fabs(r.energy_balance_residual_J) < 1e-6 * big))
    fail_msg("ledger residual %.3g J vs largest term %.3g J", r.energy_balance_residual_J, big);
  assert_true(r.snap_loss_J > 0.1 * r.energy_converted_J);
  TU_ASSERT_REL(deap_scene_capacitance(&s, s.prestretch), ORACLE_C_LP_F, 1e-12, "C(lp)");
}

/* The invariance through the simulator: Prony terms far slower than the cycle are folded as
 * frozen (a uniform pre-stress), which inside the fixed window changes nothing against the
 * elastic film with the instantaneous constants. */
static void test_sim_frozen_equals_instantaneous(void **state) {
  (void)state;
  deap_scene s;
  read_experiment(&s);
  deap_material slow = fit_relax3(), inst = fit_relax3();
  for (int k = 0; k < 3; k++) slow.tau[k] = 1e9 * (k + 1);
  inst.n_prony = 0;
  const deap_sim_result a = simulate(&inst, &s), b = simulate(&slow, &s);
  int folded = 0;
  for (size_t i = 0; i < b.n_items; i++) folded += strcmp(b.items[i].action, "folded-frozen") == 0;
  assert_int_equal(folded, 3); /* the run took the folded (pre-stress) path */
  TU_ASSERT_REL(b.capacitance_max_F, a.capacitance_max_F, 1e-7, "Cmax frozen vs instantaneous");
  TU_ASSERT_REL(b.capacitance_min_F, a.capacitance_min_F, 1e-7, "Cmin frozen vs instantaneous");
  TU_ASSERT_REL(b.energy_converted_J, a.energy_converted_J, 1e-5, "energy frozen vs instantaneous");
}

/* A frame with mechanical actuation (the electrode edge moved by an agent, then released under
 * voltage): the cycle's ledger closes (work in = converted + dissipated + snap + elastic change)
 * to rounding: the load's work is the exact change of the conservative energies (the annulus's
 * own states) plus the quadrature of the rest. */
static void test_sim_frame_mechanical_ledger(void **state) {
  (void)state;
  const char *json = "{\"side_at_prestretch_m\": 0.01, \"thickness_at_prestretch_m\": 63e-6, "
                     "\"prestretch\": 4, \"stretch_act\": 1.05, \"voltage_V\": 2000, "
                     "\"boundary\": \"frame\", \"area_ratio\": 0.25, \"dynamics\": \"quasi-static\"}";
  deap_scene s;
  deap_error e;
  if (deap_scene_parse(json, "test", NULL, &s, &e)) fail_msg("scene: %s", e.message);
  const deap_material m = fit_relax3();
  const deap_sim_result r = simulate(&m, &s);
  const double big = fmax(fmax(fabs(r.work_in_J), fabs(r.energy_converted_J)), fabs(r.dissipated_J));
  if (!(fabs(r.energy_balance_residual_J) < 1e-9 * big))
    fail_msg("ledger residual %.3g J vs largest term %.3g J", r.energy_balance_residual_J, big);
  assert_true(r.energy_converted_J > 1e-6 && r.work_in_J > r.energy_converted_J);
  assert_true(r.dissipated_J > 0);
}

/* The lumped-mass (dynamic) frame: the slow expansion at 4 kV reaches the quasi-static Cmax
 * (the oracle's, to the 8-element mesh's 2e-4), and the ledger closes to the ODE tolerance (the
 * electrode's work on the annulus integrated with the motion, its elastic change taken out at
 * each commit): 1e-5 of the largest term at rtol 1e-6. */
static void test_sim_frame_dynamic(void **state) {
  (void)state;
  deap_scene s;
  read_experiment(&s);
  const deap_material m = fit_relax3();
  deap_sim_options o = deap_sim_default_options();
  o.dynamics = DEAP_DYNAMICS_DYNAMIC;
  o.rtol = 1e-6;
  deap_sim_result r;
  deap_error e;
  if (deap_simulate(&m, &s, &o, &r, &e)) fail_msg("simulate: %s", e.message);
  assert_true(strcmp(r.integrator, "none") != 0);
  TU_ASSERT_REL(r.capacitance_max_F, ORACLE_CMAX_F, 3e-4, "dynamic Cmax vs the quasi-static oracle");
  const double big = fmax(fabs(r.actuation_energy_J), fabs(r.dissipated_J));
  if (!(fabs(r.energy_balance_residual_J) < 1e-5 * big))
    fail_msg("dynamic ledger residual %.3g J vs largest term %.3g J", r.energy_balance_residual_J, big);
  assert_true(r.dissipated_J > 0.5 * fabs(r.actuation_energy_J));
}

static double json_num(json_t *root, const char *obj, const char *key) {
  json_t *o = obj ? json_object_get(root, obj) : root;
  json_t *v = o ? json_object_get(o, key) : NULL;
  if (!json_is_number(v)) fail_msg("no number %s.%s in the simulate JSON", obj ? obj : "", key);
  return json_number_value(v);
}

/* Issue 9, must show: the experiment scene on a fit of the 5 shared relaxation files (3 terms)
 * agrees with the independent axisymmetric model within 1.5 % on Cmax and Cmin and 5 % on the
 * energy converted and on 1/2 (Cmax - C(lp)) V^2. The whole pipeline through the CLI. */
static void test_shared_fit_experiment(void **state) {
  (void)state;
  char dir[1024];
  if (!tu_shared_data("vhb4910-zhao/single-step-relaxation", dir, sizeof dir)) {
    print_message("skipped: DEAP_SHARED_DIR/data/vhb4910-zhao absent\n");
    skip();
    return;
  }
  char *tmp = tu_tempdir();
  char cmd[8192], out[65536];
  int n = snprintf(cmd, sizeof cmd, "%s fit", DEAP_CLI);
  static const char *files[5] = {"1d5", "2d0", "3d0", "4d0", "6d0"};
  for (int i = 0; i < 5; i++) n += snprintf(cmd + n, sizeof cmd - n, " --relax %s/%s.csv", dir, files[i]);
  /* --max-rows 4000: the oracle was computed on the material of the 4000-row fit (fit_relax3,
   * the default before every row was); the all-rows fit is another material */
  snprintf(cmd + n, sizeof cmd - n,
           " --gauge-length 80 --area 22 --prony-terms 3 --max-rows 4000 -o %s/relax3.json", tmp);
  if (tu_run(cmd, out, sizeof out)) fail_msg("%s\n%s", cmd, out);
  snprintf(cmd, sizeof cmd, "%s simulate %s/relax3.json %s/datasets/scenes/paper-experiment-lp4.json "
                            "--dynamics quasi-static --json 2>/dev/null",
           DEAP_CLI, tmp, DEAP_SOURCE_DIR);
  if (tu_run(cmd, out, sizeof out)) fail_msg("%s\n%s", cmd, out);
  json_error_t je;
  json_t *root = json_loads(out, 0, &je);
  if (!root) fail_msg("simulate JSON: %s\n%s", je.text, out);
  json_t *cyc = json_object_get(root, "cycle");
  const char *obj = cyc ? "cycle" : NULL;
  const double Cmax = json_num(root, obj, "capacitance_max_F");
  const double Cmin = json_num(root, obj, "capacitance_min_F");
  const double E = json_num(root, obj, "energy_converted_J");
  const double paper = json_num(root, obj, "energy_paper_convention_J");
  json_decref(root);
  TU_ASSERT_REL(paper, 0.5 * (Cmax - ORACLE_C_LP_F) * 2000.0 * 2000.0, 1e-9, "the paper's formula");
  print_message("deapfit Cmax %.4f pF Cmin %.4f pF energy %.4f uJ paper convention %.4f uJ; "
                "oracle %.4f / %.4f pF, %.4f / %.4f uJ\n", Cmax * 1e12, Cmin * 1e12, E * 1e6,
                paper * 1e6, ORACLE_CMAX_F * 1e12, ORACLE_CMIN_F * 1e12, ORACLE_E_J * 1e6,
                ORACLE_PAPER_J * 1e6);
  TU_ASSERT_REL(Cmax, ORACLE_CMAX_F, 0.015, "Cmax vs the axisymmetric oracle (issue 9: 1.5 %)");
  TU_ASSERT_REL(Cmin, ORACLE_CMIN_F, 0.015, "Cmin vs the axisymmetric oracle (issue 9: 1.5 %)");
  TU_ASSERT_REL(E, ORACLE_E_J, 0.05, "energy vs the axisymmetric oracle (issue 9: 5 %)");
  TU_ASSERT_REL(paper, ORACLE_PAPER_J, 0.05, "paper convention vs the oracle (issue 9: 5 %)");
  tu_rmtree(tmp);
  free(tmp);
}

/* The window keys of a frame scene: the area form gives the ratio; contradictions and values out
 * of range are errors naming the key. */
static void expect_scene(const char *json, int code, const char *key, double ratio) {
  deap_scene s;
  deap_error e;
  deap_error_clear(&e);
  const int rc = deap_scene_parse(json, "test", NULL, &s, &e);
  if (rc != code) fail_msg("expected %d for %s, got %d (%s)", code, json, rc, e.message);
  if (key && strcmp(e.column_name, key)) fail_msg("expected key %s for %s, got '%s' (%s)", key, json, e.column_name, e.message);
  if (!rc) TU_ASSERT_REL(s.area_ratio, ratio, 1e-12, "area ratio");
}

static void test_window_keys(void **state) {
  (void)state;
#define FR "{\"side_at_prestretch_m\": 0.01, \"thickness_at_prestretch_m\": 63e-6, \"prestretch\": 4, " \
           "\"voltage_V\": 2000, \"actuation\": \"electrical\", \"actuation_voltage_V\": 4000, "
  expect_scene(FR "\"boundary\": \"frame\", \"window_area_at_prestretch_m2\": 4e-4}", 0, NULL, 0.25);
  expect_scene(FR "\"boundary\": \"frame\", \"window_area_at_prestretch_m2\": 1e-3, \"frame_elements\": 64}", 0, NULL, 0.1);
  expect_scene(FR "\"boundary\": \"frame\", \"window_area_at_prestretch_m2\": 1e-4}", DEAP_ESCENE,
               "window_area_at_prestretch_m2", 0);
  expect_scene(FR "\"boundary\": \"frame\", \"window_area_at_prestretch_m2\": 4e-4, \"area_ratio\": 0.25}",
               DEAP_ESCENE, "window_area_at_prestretch_m2", 0);
  expect_scene(FR "\"boundary\": \"dead-load\", \"window_area_at_prestretch_m2\": 4e-4}", DEAP_ESCENE,
               "window_area_at_prestretch_m2", 0);
  expect_scene(FR "\"boundary\": \"frame\", \"frame_elements\": 2}", DEAP_ESCENE, "frame_elements", 0);
  expect_scene(FR "\"boundary\": \"frame\", \"frame_elements\": 8.5}", DEAP_ESCENE, "frame_elements", 0);
#undef FR
}

static void test_bad_input(void **state) {
  (void)state;
  deap__annulus_law L = law_elastic(1);
  deap__annulus_geom g = geom_paper(0.25, 0);
  g.B = 0.5 * g.A;
  deap__annulus *a = (deap__annulus *)&L;
  deap_error e;
  assert_int_equal(deap__annulus_create(&L, &g, &a, &e), DEAP_EINVAL);
  assert_null(a);
  g = geom_paper(0.25, 0);
  a = make(&L, &g);
  assert_int_equal(deap__annulus_step(a, -1, 0, 4, &e), DEAP_EINVAL);
  /* far beyond pull-in of the free part: no stable equilibrium, state unchanged */
  const int rc = deap__annulus_step(a, 0, 1e5, 4, &e);
  assert_true(rc == DEAP_EUNSTABLE || rc == DEAP_ENOCONV);
  deap__annulus_out o;
  deap__annulus_get(a, &o);
  TU_ASSERT_REL(o.stretch, 4, 1e-15, "state after a failed step");
  deap__annulus_free(a);
  deap__annulus_free(NULL);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_mesh_convergence),
      cmocka_unit_test(test_frozen_equals_instantaneous),
      cmocka_unit_test(test_no_annulus),
      cmocka_unit_test(test_compliant_annulus_is_free_film),
      cmocka_unit_test(test_small_voltage_closed_form),
      cmocka_unit_test(test_uniform_stays_uniform),
      cmocka_unit_test(test_energy_balance),
      cmocka_unit_test(test_charge_control_and_traction),
      cmocka_unit_test(test_interface_stiffness),
      cmocka_unit_test(test_experiment_vs_oracle),
      cmocka_unit_test(test_sim_frozen_equals_instantaneous),
      cmocka_unit_test(test_sim_frame_mechanical_ledger),
      cmocka_unit_test(test_sim_frame_dynamic),
      cmocka_unit_test(test_shared_fit_experiment),
      cmocka_unit_test(test_window_keys),
      cmocka_unit_test(test_bad_input),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
