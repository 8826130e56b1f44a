/* deapfit: a fitted parameter set and its JSON parameter file ("schema": "deapfit.params/1").
 * The file is the contract between the fit and every later tool (simulator, uncertainty, QA). */
#ifndef DEAPFIT_PARAMS_H
#define DEAPFIT_PARAMS_H

#include "deapfit/export.h"
#include "deapfit/error.h"
#include "deapfit/model.h"
#include "deapfit/record.h"
#include <stddef.h>

#ifdef __cplusplus
extern "C" {
#endif

#define DEAP_PARAMS_SCHEMA "deapfit.params/1"

/* Drucker stability of the fitted Yeoh model in one mode. */
typedef struct deap_stability {
  double range_min, range_max;      /* stretch range checked */
  double first_unstable_stretch;    /* NAN if stable over the range */
} deap_stability;

/* A parameter set: the material plus what the fit knows about it (standard errors, covariance,
 * identifiability, the fit summary and the input files). Opaque: create it with
 * deap_params_alloc, fill it with deap_fit or deap_params_read, read it through the getters
 * below, free it with deap_params_free.
 *
 * The pattern for every object of the API that grows (parameter set, simulation result, ...):
 * the public header holds only "typedef struct deap_x deap_x;", an allocator, a free that accepts
 * NULL, and getters (arrays are copied into caller-owned buffers with their size, DEAP_EINVAL if
 * too small); the struct itself lives in a private header in src/ (here src/params_internal.h),
 * which the library and the in-tree CLI, tests and tools include. A new field then changes no
 * public layout. */
typedef struct deap_params deap_params;

/* A new empty parameter set (as deap_params_init); NULL when out of memory. */
DEAP_API deap_params *deap_params_alloc(void);

/* Free a parameter set; NULL is a no-op. */
DEAP_API void deap_params_free(deap_params *p);

/* Reset a parameter set: every field empty/NAN and n_prony = 0. */
DEAP_API void deap_params_init(deap_params *p);

/* Serialise to a JSON document (caller frees with free()). NULL on out of memory. */
DEAP_API char *deap_params_to_json(const deap_params *p);

/* Write the parameter file atomically; refuses to replace an existing file unless overwrite. */
DEAP_API int deap_params_write(const char *path, const deap_params *p, int overwrite,
                               deap_error *err);

/* Read a parameter file (this schema). Fills at least material and the standard errors and
 * covariance when present. Errors name the file and the JSON key. */
DEAP_API int deap_params_read(const char *path, deap_params *p, deap_error *err);

/* Parse a JSON text (label names it in messages). */
DEAP_API int deap_params_parse(const char *text, const char *label, deap_params *p,
                               deap_error *err);

/* ---- Getters. p must not be NULL. ---- */

/* The material (values in Pa, -, s); valid as long as p. */
DEAP_API const deap_material *deap_params_material(const deap_params *p);

/* Number of fitted parameters (C10 ... plus the per-file step stresses "sigma0_<file#>" of
 * relaxation files without a stretch column); 0 for a set read without a covariance block. */
DEAP_API size_t deap_params_count(const deap_params *p);

/* Name of the i-th fitted parameter ("C10", "g_1", "tau_1", ...); NULL when i >= count. */
DEAP_API const char *deap_params_name(const deap_params *p, size_t i);

/* Value and standard error (same unit; NAN where not estimated) of a named parameter: a fitted
 * one, or a material one ("C10", "C20", "C30", "g_inf", "g_k", "tau_k") of a set read from a
 * file. Either pointer may be NULL. identifiable (may be NULL) receives 0 when the fit flagged the
 * parameter (do not trust the number), 1 otherwise. Returns 0 or DEAP_EINVAL (unknown name). */
DEAP_API int deap_params_get(const deap_params *p, const char *name, double *value,
                             double *std_error, int *identifiable);

/* Covariance of the fitted parameters in physical units, ordered as deap_params_name, copied
 * row-major into buf (n doubles). *needed (may be NULL) receives count^2. Returns 0, DEAP_EINVAL
 * when n < count^2 (buf untouched), DEAP_EDATA when the fit estimated no covariance. */
DEAP_API int deap_params_covariance(const deap_params *p, double *buf, size_t n, size_t *needed);

/* Fit summary: 1/2 sum of weighted squared residuals, unweighted RMS residual (Pa) and R^2 over
 * every row used, whether the solver met a tolerance, and the backend's name ("" when not
 * fitted). */
DEAP_API double deap_params_cost(const deap_params *p);
DEAP_API double deap_params_rms(const deap_params *p);
DEAP_API double deap_params_r2(const deap_params *p);
DEAP_API int deap_params_converged(const deap_params *p);
DEAP_API const char *deap_params_backend(const deap_params *p);

/* Number of input files of the fit, and the identifiability / stability warnings
 * ('; '-separated, "" when none). */
DEAP_API size_t deap_params_n_inputs(const deap_params *p);
DEAP_API const char *deap_params_warnings(const deap_params *p);

#ifdef __cplusplus
}
#endif
#endif
