/* A covariance read from a parameter file ("covariance", "covariance_bootstrap") checked before
 * anything samples it: a matrix that is not a covariance of the set's parameters is refused with
 * its key and the reason, never dropped or sampled. */
#include "internal.h"
#include "params_internal.h"

#include <gsl/gsl_eigen.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

/* "C10", "C20", "C30"; "g_k", "tau_k" for 1 <= k <= n_prony; "sigma0_b" (b >= 1, a relaxation
 * file's fitted step stress). */
static int known_name(const char *s, int n_prony) {
  if (!strcmp(s, "C10") || !strcmp(s, "C20") || !strcmp(s, "C30")) return 1;
  const char *digits = !strncmp(s, "g_", 2) ? s + 2 : !strncmp(s, "tau_", 4) ? s + 4
                     : !strncmp(s, "sigma0_", 7) ? s + 7 : NULL;
  if (!digits || digits[0] < '1' || digits[0] > '9') return 0;
  long k = 0;
  for (const char *d = digits; *d; d++) {
    if (*d < '0' || *d > '9' || k > 1000) return 0;
    k = 10 * k + (*d - '0');
  }
  return s[0] == 's' || k <= n_prony;
}

int deap__covariance_check(const char *label, const char *key, size_t n, const char *const *names,
                           const double *cov, size_t stride, int n_prony, deap_error *err) {
  for (size_t i = 0; i < n; i++) {
    if (!known_name(names[i], n_prony))
      return deap__fail(err, DEAP_EDATA, label, 0, 0, NULL,
                        "\"%s.names[%zu]\" is \"%.32s\": not a parameter of this set (C10, C20, "
                        "C30, g_k and tau_k for k <= %d, sigma0_b)", key, i, names[i], n_prony);
    for (size_t j = 0; j < i; j++)
      if (!strcmp(names[i], names[j]))
        return deap__fail(err, DEAP_EDATA, label, 0, 0, NULL,
                          "\"%s.names\" lists \"%.32s\" twice (at %zu and %zu)", key, names[i], j, i);
  }
  for (size_t i = 0; i < n; i++)
    for (size_t j = 0; j < n; j++)
      if (!isfinite(cov[i * stride + j]))
        return deap__fail(err, DEAP_EDATA, label, 0, 0, NULL,
                          "\"%s\" entry [%zu][%zu] (%s, %s) is not a finite number", key, i, j,
                          names[i], names[j]);
  for (size_t i = 0; i < n; i++)
    if (!(cov[i * stride + i] >= 0))
      return deap__fail(err, DEAP_EDATA, label, 0, 0, NULL,
                        "\"%s\": the variance of %s is %.6g, a variance must be >= 0", key,
                        names[i], cov[i * stride + i]);
  for (size_t i = 0; i < n; i++)
    for (size_t j = 0; j < i; j++) {
      const double a = cov[i * stride + j], b = cov[j * stride + i];
      const double scale = sqrt(cov[i * stride + i] * cov[j * stride + j]);
      if (!(fabs(a - b) <= DEAP_COV_SYMMETRY_TOL * scale))
        return deap__fail(err, DEAP_EDATA, label, 0, 0, NULL,
                          "\"%s\" is not symmetric: [%zu][%zu] (%s, %s) is %.6g but [%zu][%zu] is "
                          "%.6g (tolerance %g of sqrt(var %s * var %s))", key, i, j, names[i],
                          names[j], a, j, i, b, DEAP_COV_SYMMETRY_TOL, names[i], names[j]);
    }
  /* positive semi-definite: the eigenvalues of the correlation matrix D^-1 C D^-1 (D = sqrt of
   * the variances; a parameter of variance 0 drops out, its covariances are 0 by the symmetric
   * bound above) must be >= -DEAP_COV_PSD_TOL */
  size_t idx[DEAP_MAX_FIT_PARAMS], m = 0;
  for (size_t i = 0; i < n && m < DEAP_MAX_FIT_PARAMS; i++)
    if (cov[i * stride + i] > 0) idx[m++] = i;
  for (size_t i = 0; i < n; i++)
    for (size_t j = 0; j < n; j++)
      if (!(cov[i * stride + i] > 0) && i != j && cov[i * stride + j] != 0)
        return deap__fail(err, DEAP_EDATA, label, 0, 0, NULL,
                          "\"%s\": %s has variance 0 but covariance %.6g with %s", key, names[i],
                          cov[i * stride + j], names[j]);
  if (m == 0) return DEAP_OK;
  gsl_matrix *R = gsl_matrix_alloc(m, m);
  gsl_vector *ev = gsl_vector_alloc(m);
  gsl_eigen_symm_workspace *w = gsl_eigen_symm_alloc(m);
  int rc = !R || !ev || !w ? DEAP_FAIL(err, DEAP_ENOMEM, "out of memory") : DEAP_OK;
  if (!rc) {
    for (size_t a = 0; a < m; a++)
      for (size_t b = 0; b < m; b++) {
        const size_t i = idx[a], j = idx[b];
        const double c = 0.5 * (cov[i * stride + j] + cov[j * stride + i]);
        gsl_matrix_set(R, a, b, c / sqrt(cov[i * stride + i] * cov[j * stride + j]));
      }
    if (gsl_eigen_symm(R, ev, w))
      rc = DEAP_FAIL(err, DEAP_ESOLVER, "eigenvalues of \"%s\" failed", key);
  }
  if (!rc) {
    const double lowest = gsl_vector_min(ev);
    if (!(lowest >= -DEAP_COV_PSD_TOL))
      rc = deap__fail(err, DEAP_EDATA, label, 0, 0, NULL,
                      "\"%s\" is not positive semi-definite: its correlation matrix has the "
                      "eigenvalue %.6g (below -%g); it is not the covariance of any distribution",
                      key, lowest, DEAP_COV_PSD_TOL);
  }
  gsl_eigen_symm_free(w);
  gsl_vector_free(ev);
  gsl_matrix_free(R);
  return rc;
}
