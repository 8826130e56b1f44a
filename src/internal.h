/* Private helpers shared by the library's modules. */
#ifndef DEAP_INTERNAL_H
#define DEAP_INTERNAL_H

#include "deapfit/error.h"
#include <stddef.h>

#ifdef __cplusplus
extern "C" {
#endif

#if defined(__GNUC__)
#define DEAP_PRINTF(a, b) __attribute__((format(printf, a, b)))
/* a kernel specialised by constant arguments at each call site (rowqr.c) */
#define DEAP_ALWAYS_INLINE inline __attribute__((always_inline))
#else
#define DEAP_PRINTF(a, b)
#define DEAP_ALWAYS_INLINE inline
#endif

/* Fill err (may be NULL) and return code. file/column_name may be NULL; line/column 0 = n/a. */
int deap__fail(deap_error *err, int code, const char *file, long line, long column,
              const char *column_name, const char *fmt, ...) DEAP_PRINTF(7, 8);

/* Shorthand for errors without a location. */
#define DEAP_FAIL(err, code, ...) deap__fail((err), (code), NULL, 0, 0, NULL, __VA_ARGS__)

/* Copy at most n-1 bytes of src into dst and terminate it. */
void deap__strlcpy(char *dst, const char *src, size_t n);

/* 1 if the n values v[0..n) are all finite, else 0. 0*v is 0 for finite v and NaN for inf or
 * NaN: one branch-free pass the compiler vectorises. The one definition (lsq.c, lsq_lm.c,
 * lsq_gsl.c, lsq_ceres.cc use it). */
static inline int deap__all_finite(const double *v, size_t n) {
  double acc = 0.0;
  for (size_t i = 0; i < n; i++) acc += 0.0 * v[i];
  return acc == 0.0;
}

/* Turn GSL's abort-on-error handler off for this process. GSL keeps the handler in a global;
 * setting it to "off" is idempotent and the only global deapfit touches (conventions: fence
 * third-party error models at the boundary). Call before any GSL routine. */
void deap__gsl_quiet(void);

/* The whole of a small input file (read_capped.c) as a NUL-terminated *text of *len bytes (free
 * it). More than cap bytes is refused with DEAP_EDATA naming the cap in MiB and `what` ("scene
 * file"): by its size, unread, for a regular file; after cap + 1 bytes for a stream (FIFO,
 * /dev/zero). A directory is DEAP_EIO. Returns 0 or a status, *text NULL on failure. */
int deap__read_capped(const char *path, size_t cap, const char *what, char **text, size_t *len,
                      deap_error *err);

/* Tolerances of a covariance read from a file (src/params_covariance.c): |C_ij - C_ji| at most
 * DEAP_COV_SYMMETRY_TOL * sqrt(C_ii C_jj); every eigenvalue of its correlation matrix at least
 * -DEAP_COV_PSD_TOL (a fit's own covariance, printed to 17 digits, has them >= -1e-12). */
#define DEAP_COV_SYMMETRY_TOL 1e-9
#define DEAP_COV_PSD_TOL 1e-6

/* Check the n x n covariance cov (row stride stride) of the parameters names[0..n) of a set with
 * n_prony Prony terms, read from label's key: names known and distinct, entries finite,
 * variances >= 0, symmetric and positive semi-definite within the tolerances above. Returns 0, or
 * DEAP_EDATA naming label, the key and the reason (DEAP_ENOMEM). */
int deap__covariance_check(const char *label, const char *key, size_t n, const char *const *names,
                           const double *cov, size_t stride, int n_prony, deap_error *err);

#ifdef __cplusplus
}
#endif
#endif
