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
#include "qlv_internal.h"

#include <math.h>
#include <stddef.h>
#include <string.h>
#include <strings.h>

static const char *const slack_names[] = {"none", "cut", "film"};
static const char *const formulation_names[] = {"nominal", "cauchy"};

const char *deap_slack_name(deap_slack slack) {
  return (unsigned)slack < sizeof slack_names / sizeof *slack_names ? slack_names[slack] : NULL;
}

int deap_slack_parse(const char *name, deap_slack *slack) {
  for (unsigned i = 0; name && i < sizeof slack_names / sizeof *slack_names; i++)
    if (!strcasecmp(name, slack_names[i])) {
      *slack = (deap_slack)i;
      return DEAP_OK;
    }
  return DEAP_EINVAL;
}

const char *deap_formulation_name(deap_formulation form) {
  return (unsigned)form < sizeof formulation_names / sizeof *formulation_names ? formulation_names[form]
                                                                                : NULL;
}

int deap_formulation_parse(const char *name, deap_formulation *form) {
  for (unsigned i = 0; name && i < sizeof formulation_names / sizeof *formulation_names; i++)
    if (!strcasecmp(name, formulation_names[i])) {
      *form = (deap_formulation)i;
      return DEAP_OK;
    }
  return DEAP_EINVAL;
}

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

/* The relaxed stress that drives the recursion at stretch l, and its basis d/dC: the nominal
 * Yeoh stress Pe, or the Cauchy stress sigma_e = l Pe (model.md section 2, FE-consistent
 * variant). */
double deap__qlv_driver(deap_formulation form, double l, double Pe, double dPe, double *dD) {
  if (form != DEAP_FORM_QLV_CAUCHY) {
    if (dD) *dD = dPe;
    return Pe;
  }
  if (dD) *dD = Pe + l * dPe;
  return l * Pe;
}

double deap__qlv_nominal(deap_formulation form, double l, double s) {
  return form == DEAP_FORM_QLV_CAUCHY ? s * (1.0 / l) : s; /* as P = sigma * (1 / l) below */
}

double deap__qlv_film_driver(double se, double N, double D, int *slack) {
  *slack = D * se + N < 0.0;
  return *slack && D > 0.0 ? -N / D : se;
}

static double driver_stress(deap_mode mode, deap_formulation form, const double C[DEAP_YEOH_N],
                            double stretch, double *basis) {
  const double Pe = deap_yeoh_stress(mode, C, stretch, basis, NULL);
  if (form != DEAP_FORM_QLV_CAUCHY) return Pe;
  if (basis)
    for (int j = 0; j < DEAP_YEOH_N; j++) basis[j] *= stretch;
  return deap__qlv_driver(form, stretch, Pe, 0.0, NULL);
}

/* dE/dp of the slack film's zero-stress driver E = -N / D (see qlv_film) into dFn. */
static void film_sensitivity(int K, const double *g, const step_coef *coef, const double *u,
                             double F, double E, double D,
                             double S[][DEAP_YEOH_N + 2 * DEAP_MAX_PRONY], const double *dF,
                             size_t np, double *dFn) {
  for (size_t p = 0; p < np; p++) {
    double dN = 0.0;
    for (int k = 0; k < K; k++) dN += g[k] * (coef[k].a * S[k][p] - coef[k].b * dF[p]);
    dFn[p] = dN;
  }
  for (int k = 0; k < K; k++) {
    const step_coef c = coef[k];
    const size_t pg = DEAP_YEOH_N + 2 * (size_t)k, pt = pg + 1;
    /* explicit dN/dg_k + E dD/dg_k with dD/dg_k = -(1 - b_k) (g_inf = 1 - sum g), and the same
     * for tau_k with dD/dtau_k = g_k b_k' */
    dFn[pg] += (c.a * u[k] - c.b * F) - E * (1.0 - c.b);
    dFn[pt] += g[k] * (c.da * u[k] - c.db * F) + E * g[k] * c.db;
  }
  for (size_t p = 0; p < np; p++) dFn[p] = -dFn[p] / D;
}

/* Slack film (DEAP_SLACK_FILM), any formulation. While taut the film's driver F is the grip's,
 * F = se(l); where that would give a compressive stress the film is slack and F is instead the
 * driver at the film's own stretch, the one at which the stress vanishes. One step of the
 * recursion gives the stress as g_inf F' + sum g_k (a_k u_k + b_k (F' - F)), linear in the new F'
 * with slope D = g_inf + sum g_k b_k > 0, so the zero-stress driver is E = -N / D with
 * N = sum g_k (a_k u_k - b_k F), and F' = max(se(l), E): the film is taken up again when the grip's
 * driver reaches the film's. While slack u_k and F depend on every parameter, so the sensitivities
 * are full: S[k][p] = du_k/dp and dF[p] (p = C10, C20, C30, g_1, tau_1, ...), and
 * dE/dp = -(dN/dp + E dD/dp) / D. Rows where the film is slack carry P = 0 and a zero Jacobian row.
 * Writes stress (and jac, n x (3 + 2K)) from scratch. */
static int qlv_film(const deap_material *mat, deap_mode mode, const double *time,
                    const double *stretch, size_t n, double *stress, double *jac) {
  const int K = mat->n_prony;
  const size_t np = (size_t)(DEAP_YEOH_N + 2 * K);
  const double C[DEAP_YEOH_N] = {mat->C10, mat->C20, mat->C30};
  const double g_inf = deap_material_g_inf(mat);
  const double *g = mat->g;
  double u[DEAP_MAX_PRONY], S[DEAP_MAX_PRONY][DEAP_YEOH_N + 2 * DEAP_MAX_PRONY];
  double dF[DEAP_YEOH_N + 2 * DEAP_MAX_PRONY] = {0}, dFn[DEAP_YEOH_N + 2 * DEAP_MAX_PRONY];
  double phi[DEAP_YEOH_N];
  step_coef coef[DEAP_MAX_PRONY];
  /* Row 0: the jump from the unstretched state; a compressive start leaves the film slack at
   * its natural length (F = 0). */
  double F = driver_stress(mode, mat->formulation, C, stretch[0], phi);
  const int slack0 = F < 0.0;
  if (slack0) F = 0.0;
  else
    for (int j = 0; j < DEAP_YEOH_N; j++) dF[j] = phi[j];
  for (int k = 0; k < K; k++) {
    u[k] = F;
    for (size_t p = 0; p < np; p++) S[k][p] = dF[p];
  }
  const double scale0 = mat->formulation == DEAP_FORM_QLV_CAUCHY ? 1.0 / stretch[0] : 1.0;
  stress[0] = F * scale0;
  if (jac)
    for (size_t p = 0; p < np; p++) jac[p] = dF[p] * scale0;
  for (size_t i = 1; i < n; i++) {
    const double dt = time[i] - time[i - 1];
    if (!(dt > 0.0)) return DEAP_EINVAL;
    double D = g_inf, N = 0.0;
    for (int k = 0; k < K; k++) {
      coef[k] = step_coef_compute(dt, mat->tau[k]);
      D += g[k] * coef[k].b;
      N += g[k] * (coef[k].a * u[k] - coef[k].b * F);
    }
    const double se = driver_stress(mode, mat->formulation, C, stretch[i], phi);
    /* the trial stress with the grip's driver is D se + N; D = 0 (g_inf = 0 and every term much
     * faster than the step) leaves no film stretch at which the
     * stress vanishes, so such a row is only cut */
    int slack;
    const double Fn = deap__qlv_film_driver(se, N, D, &slack);
    const int own = slack && D > 0.0;
    if (jac) {
      for (size_t p = 0; p < np; p++) dFn[p] = p < DEAP_YEOH_N ? phi[p] : 0.0;
      if (own) film_sensitivity(K, g, coef, u, F, Fn, D, S, dF, np, dFn);
      for (int k = 0; k < K; k++) {
        const step_coef c = coef[k];
        for (size_t p = 0; p < np; p++) S[k][p] = c.a * S[k][p] + c.b * (dFn[p] - dF[p]);
        S[k][DEAP_YEOH_N + 2 * k + 1] += c.da * u[k] + c.db * (Fn - F); /* uses u_k(n) */
      }
    }
    double P = g_inf * Fn;
    for (int k = 0; k < K; k++) {
      u[k] = coef[k].a * u[k] + coef[k].b * (Fn - F);
      P += g[k] * u[k];
    }
    const double scale = mat->formulation == DEAP_FORM_QLV_CAUCHY ? 1.0 / stretch[i] : 1.0;
    stress[i] = slack ? 0.0 : deap__qlv_nominal(mat->formulation, stretch[i], P);
    if (jac) {
      double *row = jac + i * np;
      for (size_t p = 0; p < np; p++) {
        double d = g_inf * dFn[p];
        for (int k = 0; k < K; k++) d += g[k] * S[k][p];
        row[p] = slack ? 0.0 : d * scale;
      }
      for (int k = 0; k < K && !slack; k++) row[DEAP_YEOH_N + 2 * k] += (u[k] - Fn) * scale;
      memcpy(dF, dFn, np * sizeof *dF);
    }
    F = Fn;
  }
  return DEAP_OK;
}

/* qlv_recursion for mat->n_prony terms (one copy per K, see above). */
static int recursion(const deap_material *mat, const double *time, size_t n, double *stress,
                     double *jac) {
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

int deap__qlv_driver_rows(const deap_material *mat, deap_mode mode, const double *stretch,
                          size_t n, double *driver) {
  if (!mat || !stretch || !driver || !deap_mode_get(mode) || !deap_formulation_name(mat->formulation))
    return DEAP_EINVAL;
  const double C[DEAP_YEOH_N] = {mat->C10, mat->C20, mat->C30};
  for (size_t i = 0; i < n; i++) driver[i] = driver_stress(mode, mat->formulation, C, stretch[i], NULL);
  return DEAP_OK;
}

int deap__qlv_history(const deap_material *mat, const double *time, const double *stretch, size_t n,
                      double *stress) {
  if (!mat || !time || !stretch || !stress || n == 0 || !prony_valid(mat)) return DEAP_EINVAL;
  int rc = recursion(mat, time, n, stress, NULL);
  if (rc || mat->formulation != DEAP_FORM_QLV_CAUCHY) return rc;
  for (size_t i = 0; i < n; i++) stress[i] *= 1.0 / stretch[i];
  return DEAP_OK;
}

int deap_qlv_stress(const deap_material *mat, deap_mode mode, const double *time,
                    const double *stretch, size_t n, double *stress, double *jac) {
  if (!mat || !time || !stretch || !stress || n == 0 || !deap_mode_get(mode) ||
      !prony_valid(mat) || !deap_slack_name(mat->slack) ||
      !deap_formulation_name(mat->formulation))
    return DEAP_EINVAL;
  const size_t np = deap_material_n_params(mat);
  const double C[DEAP_YEOH_N] = {mat->C10, mat->C20, mat->C30};
  const int cauchy = mat->formulation == DEAP_FORM_QLV_CAUCHY;
  /* First pass: the relaxed stress and its basis, into the caller's output arrays (no
   * allocation; independent rows, so this pipelines, and the recursion below makes no calls). */
  for (size_t i = 0; i < n; i++)
    stress[i] = driver_stress(mode, mat->formulation, C, stretch[i], jac ? jac + i * np : NULL);
  int rc = recursion(mat, time, n, stress, jac);
  if (rc) return rc;
  int compressive = 0;
  for (size_t i = 0; i < n; i++) {
    if (cauchy) { /* P = sigma / l */
      const double r = 1.0 / stretch[i];
      stress[i] *= r;
      for (size_t p = 0; jac && p < np; p++) jac[i * np + p] *= r;
    }
    if (stress[i] < 0.0) compressive = 1;
  }
  if (!compressive || mat->slack == DEAP_SLACK_NONE) return DEAP_OK;
  /* A film that never goes slack is the model above exactly; one that does is recomputed. */
  if (mat->slack == DEAP_SLACK_FILM) return qlv_film(mat, mode, time, stretch, n, stress, jac);
  for (size_t i = 0; i < n; i++)
    if (stress[i] < 0.0) {
      stress[i] = 0.0;
      for (size_t p = 0; jac && p < np; p++) jac[i * np + p] = 0.0;
    }
  return DEAP_OK;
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
