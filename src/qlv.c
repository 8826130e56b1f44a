/* Quasi-linear viscoelasticity (model.md section 2): the Fung hereditary integral
 * P(t) = int G(t-s) dPe(l(s))/ds ds with G(t) = g_inf + sum_k g_k exp(-t/tau_k), evaluated by the
 * recursive internal-variable update, with exact forward sensitivities for every parameter.
 *
 * Formulation. Write h_k = g_k u_k: u_k is the internal variable of a unit-weight term, so h_k is
 * linear in g_k and dh_k/dg_k = u_k with no division by g_k (g_k = 0 is legal). Over a step dt,
 * with x = dt/tau_k, a = exp(-x), b = (1 - a)/x (exact when Pe is linear in time over the step):
 *   u_k(n+1) = a u_k(n) + b (Pe(n+1) - Pe(n)),   P(n+1) = g_inf Pe(n+1) + sum_k g_k u_k(n+1).
 * Pe is linear in C = (C10, C20, C30) with basis phi_j = dPe/dC_j, so U_kj = du_k/dC_j follows the
 * same recursion driven by phi_j. v_k = du_k/dtau_k follows
 *   v_k(n+1) = a v_k(n) + a' u_k(n) + b' (Pe(n+1) - Pe(n)),
 * a' = da/dtau = a x / tau, b' = db/dtau = (1 - a (1 + x)) / (x tau).
 * Then dP/dC_j = g_inf phi_j + sum_k g_k U_kj, dP/dg_k = u_k - Pe (g_inf = 1 - sum g), and
 * dP/dtau_k = g_k v_k.
 *
 * Initial state. The history starts from the unstretched, stress-free state and stretch[0] is
 * applied as an instantaneous jump at time[0]: u_k(0) = Pe(0), so P(0) = Pe(0) (the instantaneous
 * response). For stretch[0] = 1 (Pe(0) = 0, the usual start of a test) this coincides with a
 * material at rest; for a pre-stretched start it is the step response, which makes a sampled step
 * in stretch reproduce P = Pe G(t) exactly. */
#include "deapfit/error.h"
#include "deapfit/model.h"

#include <math.h>
#include <stddef.h>

/* Step coefficients of one Prony term, and their derivatives with respect to tau. */
typedef struct step_coef {
  double a, b, da, db;
} step_coef;

/* db/dtau = (1 - a (1 + x)) / (x tau) = (1 - a) / dt - a / tau. For small x the difference loses
 * digits to cancellation (relative error ~ 2 eps / x), so below x = 1e-2 use the series
 * 1 - a (1 + x) = x^2 sum_{n>=2} (-1)^n (n-1)/n! x^(n-2), whose kept terms reach
 * x^6 * 7/8! < 2e-16 of the leading one. The second form stays finite when x overflows to inf
 * (tau subnormal): db -> 1/dt, the derivative of the viscous limit b ~ tau/dt. */
static double db_dtau(double x, double dt, double tau, double a, double one_minus_a) {
  if (x < 1e-2)
    return x * (1.0 / 2 - x * (1.0 / 3 - x * (1.0 / 8 - x * (1.0 / 30 - x * (1.0 / 144 -
                                                               x * (1.0 / 840 - x / 5760)))))) /
           tau;
  return one_minus_a / dt - a / tau;
}

static step_coef step_coef_compute(double dt, double tau) {
  const double x = dt / tau;
  step_coef c;
  c.a = exp(-x);
  const double one_minus_a = -expm1(-x); /* accurate for x -> 0 */
  c.b = one_minus_a / x;                 /* -> 1 as x -> 0, -> 1/x as x -> inf */
  c.da = c.a > 0.0 ? c.a * x / tau : 0.0; /* a = 0 when x is huge: avoid 0 * inf */
  c.db = db_dtau(x, dt, tau, c.a, one_minus_a);
  return c;
}

/* Reuse the step coefficients while dt stays within this relative distance of the dt they were
 * computed for. Time stamps read from text at t ~ 1800 s carry absolute rounding ~ 4e-13 s, so the
 * differences of a nominally constant 0.02 s sampling differ in the last ~11 digits and exact
 * equality holds only for about half of the steps of the real files. A relative change 1e-9 in dt
 * changes a = exp(-dt/tau) by at most 0.37e-9 (max of x e^-x) and the stress by ~1e-9 relative:
 * far below the 1e-4 s resolution of the time stamps themselves. The choice depends on time only,
 * so the Jacobian stays the exact derivative of the evaluated function. */
#define DEAP_QLV_DT_REUSE_RTOL 1e-9

static int prony_valid(const deap_material *mat) {
  if (mat->n_prony < 0 || mat->n_prony > DEAP_MAX_PRONY) return 0;
  for (int k = 0; k < mat->n_prony; k++)
    if (!(mat->tau[k] > 0.0) || !isfinite(mat->tau[k]) || !isfinite(mat->g[k])) return 0;
  return 1;
}

#if defined(__GNUC__)
#define DEAP_ALWAYS_INLINE inline __attribute__((always_inline))
#else
#define DEAP_ALWAYS_INLINE inline
#endif

/* The recursion over rows 1..n-1 for exactly K terms. It is inlined once per K from a switch, so K
 * is a constant in each copy: the term loops unroll and u, v, U stay in registers instead of
 * making a store-to-load round trip per row (that halves the time per row). On entry stress[i]
 * holds Pe(i) and, if jac is not NULL, jac row i starts with phi(i) = dPe/dC (both written by
 * the caller's first pass); on return they hold P and dP/dparam. Returns DEAP_EINVAL at the first
 * non-increasing time step. */
static DEAP_ALWAYS_INLINE int qlv_recursion(const deap_material *mat, const int K,
                                            const double *time, size_t n, double *stress,
                                            double *jac) {
  const size_t np = (size_t)(DEAP_YEOH_N + 2 * K);
  const double g_inf = deap_material_g_inf(mat);
  double g[DEAP_MAX_PRONY], tau[DEAP_MAX_PRONY];
  double u[DEAP_MAX_PRONY], v[DEAP_MAX_PRONY], U[DEAP_MAX_PRONY][DEAP_YEOH_N];
  step_coef coef[DEAP_MAX_PRONY] = {{0.0, 0.0, 0.0, 0.0}}; /* set at row 1 (dt_coef < 0) */
  double Pe_prev = stress[0], phi_prev[DEAP_YEOH_N] = {0.0, 0.0, 0.0};
  if (jac)
    for (int j = 0; j < DEAP_YEOH_N; j++) phi_prev[j] = jac[j];

  /* Instantaneous jump from the unstretched state at time[0] (see the file comment): u = Pe(0),
   * so stress[0] = Pe(0) stays, and its Jacobian row is (phi(0), 0, ..., 0). */
  for (int k = 0; k < K; k++) {
    g[k] = mat->g[k];
    tau[k] = mat->tau[k];
    u[k] = Pe_prev;
    v[k] = 0.0;
    for (int j = 0; j < DEAP_YEOH_N; j++) U[k][j] = phi_prev[j];
  }
  if (jac)
    for (size_t p = DEAP_YEOH_N; p < np; p++) jac[p] = 0.0;

  double dt_coef = -1.0; /* dt the coefficients were computed for; none yet */
  for (size_t i = 1; i < n; i++) {
    const double dt = time[i] - time[i - 1];
    if (!(dt > 0.0)) return DEAP_EINVAL; /* also catches NaN */
    if (!(fabs(dt - dt_coef) <= DEAP_QLV_DT_REUSE_RTOL * dt_coef)) {
      for (int k = 0; k < K; k++) coef[k] = step_coef_compute(dt, tau[k]);
      dt_coef = dt;
    }
    const double Pe = stress[i];
    const double dPe = Pe - Pe_prev;
    Pe_prev = Pe;
    double P = g_inf * Pe;
    if (!jac) {
      for (int k = 0; k < K; k++) {
        u[k] = coef[k].a * u[k] + coef[k].b * dPe;
        P += g[k] * u[k];
      }
    } else {
      double *row = jac + i * np;
      double dphi[DEAP_YEOH_N];
      for (int j = 0; j < DEAP_YEOH_N; j++) {
        const double phi = row[j];
        dphi[j] = phi - phi_prev[j];
        phi_prev[j] = phi;
        row[j] = g_inf * phi;
      }
      for (int k = 0; k < K; k++) {
        const step_coef c = coef[k];
        v[k] = c.a * v[k] + c.da * u[k] + c.db * dPe; /* uses u_k(n): update before u */
        u[k] = c.a * u[k] + c.b * dPe;
        for (int j = 0; j < DEAP_YEOH_N; j++) {
          U[k][j] = c.a * U[k][j] + c.b * dphi[j];
          row[j] += g[k] * U[k][j];
        }
        P += g[k] * u[k];
        row[DEAP_YEOH_N + 2 * k] = u[k] - Pe;
        row[DEAP_YEOH_N + 2 * k + 1] = g[k] * v[k];
      }
    }
    stress[i] = P;
  }
  return DEAP_OK;
}

int deap_qlv_stress(const deap_material *mat, deap_mode mode, const double *time,
                    const double *stretch, size_t n, double *stress, double *jac) {
  if (!mat || !time || !stretch || !stress || n == 0 || !deap_mode_get(mode) ||
      !prony_valid(mat))
    return DEAP_EINVAL;
  const size_t np = deap_material_n_params(mat);
  const double C[DEAP_YEOH_N] = {mat->C10, mat->C20, mat->C30};
  /* First pass: the instantaneous Yeoh stress and its basis, into the caller's output arrays (no
   * allocation; independent rows, so this pipelines, and the recursion below makes no calls). */
  for (size_t i = 0; i < n; i++)
    stress[i] = deap_yeoh_stress(mode, C, stretch[i], jac ? jac + i * np : NULL, NULL);
  switch (mat->n_prony) {
  case 0: return qlv_recursion(mat, 0, time, n, stress, jac);
  case 1: return qlv_recursion(mat, 1, time, n, stress, jac);
  case 2: return qlv_recursion(mat, 2, time, n, stress, jac);
  case 3: return qlv_recursion(mat, 3, time, n, stress, jac);
  case 4: return qlv_recursion(mat, 4, time, n, stress, jac);
  case 5: return qlv_recursion(mat, 5, time, n, stress, jac);
  case 6: return qlv_recursion(mat, 6, time, n, stress, jac);
  case 7: return qlv_recursion(mat, 7, time, n, stress, jac);
  default: return qlv_recursion(mat, DEAP_MAX_PRONY, time, n, stress, jac);
  }
}

int deap_qlv_step_stress(const deap_material *mat, double stress_instantaneous, const double *time,
                         size_t n, double *stress, double *jac) {
  if (!mat || !time || !stress || n == 0 || !prony_valid(mat) || !(time[0] >= 0.0))
    return DEAP_EINVAL;
  const int K = mat->n_prony;
  const size_t np = 1 + 2 * (size_t)K;
  const double g_inf = deap_material_g_inf(mat);
  for (size_t i = 0; i < n; i++) {
    if (i > 0 && !(time[i] > time[i - 1])) return DEAP_EINVAL;
    const double t = time[i];
    double G = g_inf;
    double *row = jac ? jac + i * np : NULL;
    for (int k = 0; k < K; k++) {
      const double tau = mat->tau[k];
      const double e = exp(-t / tau);
      G += mat->g[k] * e;
      if (row) {
        /* d/dg_k includes g_inf = 1 - sum g: e - 1; d/dtau_k: g_k e t / tau^2 */
        row[1 + 2 * k] = stress_instantaneous * (e - 1.0);
        row[2 + 2 * k] = stress_instantaneous * mat->g[k] * e * (t / tau) / tau;
      }
    }
    stress[i] = stress_instantaneous * G;
    if (row) row[0] = G;
  }
  return DEAP_OK;
}
