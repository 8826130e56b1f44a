/* The streamed QLV evaluation (fit_eval.c, problem.stream): the backends see the n_p + 1 rows
 * s [z; rho], s [R M; 0] of the streaming QR factor of the weighted [J | r] instead of the n_res
 * rows. Oracles: the stored-Jacobian (dense) path of the same problem, which must give the same
 * cost, gradient J^T r and normal matrix J^T J, central differences of the dense cost for the
 * gradient, and the same optimum from the same start. The records cover every kind of block: a
 * relaxation with a ramp, a loading-unloading cycle whose unloading goes slack (film model), and
 * an ideal step without stretch (its own sigma0 column). */
#include "testutil.h"
#include "deapfit/fit.h"
#include "deapfit/synth.h"
#include "fit_internal.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

static const deap_material truth = {.C10 = 2.5e4, .C20 = 120.0, .C30 = 6.0, .n_prony = 2,
                                    .g = {0.35, 0.25}, .tau = {3.0, 60.0},
                                    .slack = DEAP_SLACK_FILM};

static deap_record *synth_named(const char *name, const deap_synth_options *o) {
  return tu_synth_named(&truth, name, o);
}

/* A relaxation at 2.2, a cycle to 2.6 (1 % noise) and an ideal step P = 40 kPa G(t). */
static size_t make_records(deap_record **recs) {
  deap_synth_options r = deap_synth_default_options();
  r.protocol = DEAP_PROTO_RELAXATION;
  r.ramp_time = 1.0;
  r.hold_time = 200.0;
  r.n_points = 300;
  r.noise_rel = 0.01;
  r.stretch_max = 2.2;
  r.seed = 21;
  recs[0] = synth_named("relax-2.2", &r);
  deap_synth_options c = deap_synth_default_options();
  c.protocol = DEAP_PROTO_CYCLIC;
  c.n_points = 300;
  c.noise_rel = 0.01;
  c.stretch_max = 2.6;
  c.rate = 0.1;
  c.seed = 22;
  recs[1] = synth_named("cycle-2.6", &c);
  enum { n = 200 };
  double t[n], P[n];
  for (int i = 0; i < n; i++) {
    t[i] = 0.05 * exp(0.04 * i);
    P[i] = 4e4 * (0.4 + 0.35 * exp(-t[i] / 3.0) + 0.25 * exp(-t[i] / 60.0)) * (1 + 0.003 * sin(7.0 * i));
  }
  deap_error err;
  if (deap_record_from_arrays("step", DEAP_TEST_RELAXATION, DEAP_MODE_UNIAXIAL, n, t, NULL, P,
                              &recs[2], &err))
    fail_msg("step record: %s", err.message);
  return 3;
}

static void build(deap_record **recs, size_t n, deap_jacobian_kind kind, problem *pb) {
  deap_fit_options o = deap_fit_default_options();
  o.max_rows_per_file = 0;
  o.lsq.jacobian = kind;
  deap_error err;
  if (deap__problem_build((const deap_record *const *)recs, n, &o, 2, 1, pb, &err))
    fail_msg("problem: %s", err.message);
  deap__problem_scale(pb);
  pb->n_free = pb->n_p;
  for (size_t i = 0; i < pb->n_p; i++) pb->free_idx[i] = (int)i;
}

/* Cost |r|^2 / 2, gradient J^T r and J^T J (full, nf x nf) of the rows the backend sees. */
static double normal_eqs(problem *pb, const double *x, double *g, double *A) {
  const size_t m = deap__solver_rows(pb), nf = pb->n_free;
  double *r = malloc(m * sizeof *r), *J = malloc(m * nf * sizeof *J), *r2 = malloc(m * sizeof *r2);
  assert_non_null(r);
  assert_non_null(J);
  assert_non_null(r2);
  assert_int_equal(deap__fit_jacobian(x, r, J, pb), 0);
  /* the residual callback alone gives the same rows as the Jacobian callback's */
  assert_int_equal(deap__fit_residual(x, r2, pb), 0);
  for (size_t i = 0; i < m; i++) assert_true(r2[i] == r[i]);
  double cost = 0;
  for (size_t i = 0; i < m; i++) cost += 0.5 * r[i] * r[i];
  for (size_t a = 0; a < nf; a++) {
    g[a] = 0;
    for (size_t i = 0; i < m; i++) g[a] += J[i * nf + a] * r[i];
    for (size_t b = 0; b < nf; b++) {
      double v = 0;
      for (size_t i = 0; i < m; i++) v += J[i * nf + a] * J[i * nf + b];
      A[a * nf + b] = v;
    }
  }
  free(r);
  free(J);
  free(r2);
  return cost;
}

/* A point away from the optimum: the truth with every constant moved. */
static void off_point(const problem *pb, double *u) {
  deap_material m = truth;
  m.C10 *= 1.1, m.C20 *= 0.7, m.C30 *= 1.4;
  m.g[0] = 0.3, m.g[1] = 0.3, m.tau[0] = 2.0, m.tau[1] = 90.0;
  double sigma0[DEAP_MAX_INPUTS] = {0};
  sigma0[2] = 3.8e4;
  deap__phys_to_u(pb, &m, sigma0, u, 1);
}

static void test_stream_equals_dense(void **state) {
  (void)state;
  deap_record *recs[3];
  const size_t n = make_records(recs);
  problem ps, pd;
  build(recs, n, DEAP_JAC_ANALYTIC, &ps);
  build(recs, n, DEAP_JAC_FORWARD, &pd);
  assert_true(ps.stream && !pd.stream);
  assert_int_equal(deap__solver_rows(&ps), ps.n_p + 1);
  assert_int_equal(deap__solver_rows(&pd), pd.n_res);
  double u[MAX_P], gs[MAX_P], gd[MAX_P], As[MAX_P * MAX_P], Ad[MAX_P * MAX_P];
  off_point(&ps, u);
  const size_t p = ps.n_p;
  const double cs = normal_eqs(&ps, u, gs, As), cd = normal_eqs(&pd, u, gd, Ad);
  printf("cost stream %.15g dense %.15g (%zu rows, %zu parameters)\n", cs, cd, pd.n_res, p);
  assert_true(fabs(cs - cd) <= 1e-12 * cd);
  double gmax = 0, amax = 0;
  for (size_t a = 0; a < p; a++) gmax = fmax(gmax, fabs(gd[a]));
  for (size_t a = 0; a < p * p; a++) amax = fmax(amax, fabs(Ad[a]));
  for (size_t a = 0; a < p; a++) {
    assert_true(fabs(gs[a] - gd[a]) <= 1e-10 * gmax);
    for (size_t b = 0; b < p; b++)
      assert_true(fabs(As[a * p + b] - Ad[a * p + b]) <= 1e-10 * amax);
  }
  /* the gradient against central differences of the dense cost */
  for (size_t a = 0; a < p; a++) {
    double up[MAX_P], gtmp[MAX_P], Atmp[MAX_P * MAX_P];
    const double h = 1e-6 * fmax(1.0, fabs(u[a]));
    memcpy(up, u, sizeof up);
    up[a] = u[a] + h;
    const double cp = normal_eqs(&pd, up, gtmp, Atmp);
    up[a] = u[a] - h;
    const double cm = normal_eqs(&pd, up, gtmp, Atmp);
    const double fd = (cp - cm) / (2 * h);
    assert_true(fabs(fd - gs[a]) <= 1e-5 * gmax);
  }
  deap__problem_free(&ps);
  deap__problem_free(&pd);
  for (size_t i = 0; i < n; i++) deap_record_free(recs[i]);
}

/* Both paths from the same start reach the same optimum (the backends' steps depend only on the
 * cost, J^T J and J^T r, which agree to rounding). */
static void test_stream_same_optimum(void **state) {
  (void)state;
  deap_record *recs[3];
  const size_t n = make_records(recs);
  const char *backends[] = {"gsl", "lm", "ceres"};
  for (int be = 0; be < 3; be++) {
    if (!deap_lsq_backend_find(backends[be])) continue;
    problem ps, pd;
    build(recs, n, DEAP_JAC_ANALYTIC, &ps);
    build(recs, n, DEAP_JAC_FORWARD, &pd);
    deap_fit_options o = deap_fit_default_options();
    o.backend = backends[be];
    o.max_rows_per_file = 0;
    const double C[3] = {truth.C10, truth.C20, truth.C30};
    candidate cs, cd;
    deap_error err;
    assert_int_equal(deap__fit_fixed_K(&ps, &o, C, &cs, &err), 0);
    assert_int_equal(deap__fit_fixed_K(&pd, &o, C, &cd, &err), 0);
    deap_material ms, md;
    double s0s[DEAP_MAX_INPUTS], s0d[DEAP_MAX_INPUTS];
    deap__u_to_phys(&ps, cs.u, &ms, s0s);
    deap__u_to_phys(&pd, cd.u, &md, s0d);
    printf("%s: cost stream %.12g dense %.12g, C10 %.9g / %.9g, iterations %d / %d\n", backends[be],
           cs.cost, cd.cost, ms.C10, md.C10, cs.summary.iterations, cd.summary.iterations);
    assert_true(fabs(cs.cost - cd.cost) <= 1e-9 * cd.cost);
    assert_true(fabs(ms.C10 - md.C10) <= 1e-5 * md.C10);
    for (int k = 0; k < 2; k++) {
      assert_true(fabs(ms.g[k] - md.g[k]) <= 1e-5);
      assert_true(fabs(ms.tau[k] - md.tau[k]) <= 1e-4 * md.tau[k]);
    }
    deap__problem_free(&ps);
    deap__problem_free(&pd);
  }
  for (size_t i = 0; i < n; i++) deap_record_free(recs[i]);
}

/* A row cap that drops rows says so, and that its effect was not measured; every row, no such
 * warning. */
static void test_downsampling_stated(void **state) {
  (void)state;
  deap_record *recs[3];
  const size_t n = make_records(recs);
  deap_params *p = malloc(sizeof *p);
  assert_non_null(p);
  deap_fit_options o = deap_fit_default_options();
  o.prony_terms = 2;
  o.prediction_error = 0;
  deap_error err;
  o.max_rows_per_file = 0;
  assert_int_equal(deap_fit((const deap_record *const *)recs, n, &o, p, &err), 0);
  assert_null(strstr(p->warnings, "rows downsampled"));
  o.max_rows_per_file = 100;
  assert_int_equal(deap_fit((const deap_record *const *)recs, n, &o, p, &err), 0);
  assert_non_null(strstr(p->warnings, "rows downsampled to at most 100 per file"));
  assert_non_null(strstr(p->warnings, "not measured"));
  free(p);
  for (size_t i = 0; i < n; i++) deap_record_free(recs[i]);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_stream_equals_dense),
      cmocka_unit_test(test_stream_same_optimum),
      cmocka_unit_test(test_downsampling_stated),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
