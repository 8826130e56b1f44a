/* deapfit: a fitted parameter set and its JSON parameter file ("schema": "deapfit.params/1").
 * The file is the contract between the fit and every later tool (simulator, uncertainty, QA). */
#ifndef DEAPFIT_PARAMS_H
#define DEAPFIT_PARAMS_H

#include "deapfit/error.h"
#include "deapfit/model.h"
#include "deapfit/record.h"
#include <stddef.h>

#ifdef __cplusplus
extern "C" {
#endif

#define DEAP_PARAMS_SCHEMA "deapfit.params/1"
#define DEAP_MAX_FIT_PARAMS 40
#define DEAP_MAX_INPUTS 32
#define DEAP_NAME_LEN 32

/* Statistics of one input file in a fit. */
typedef struct deap_input_stat {
  char path[512];
  char sha256[65];
  deap_test_kind kind;
  deap_mode mode;
  size_t rows;                 /* rows read from the file */
  size_t rows_used;            /* rows entering the fit (branch selection, downsampling) */
  double weight;               /* residual weight applied (1/Pa) */
  double peak_stretch;         /* NAN without a stretch column */
  double peak_stress_Pa;
  double rms_Pa;               /* unweighted RMS residual over the rows used */
  double r2;
  double stress_instantaneous_Pa; /* relaxation file without stretch: fitted step stress; else NAN */
} deap_input_stat;

/* Drucker stability of the fitted Yeoh model in one mode. */
typedef struct deap_stability {
  double range_min, range_max;      /* stretch range checked */
  double first_unstable_stretch;    /* NAN if stable over the range */
} deap_stability;

/* How well a fit predicts one of its files when that file is left out of it. */
typedef struct deap_file_prediction {
  char path[512];
  double rms_Pa;  /* RMS of (predicted - measured) nominal stress over all the file's rows */
  double rms_pct; /* the same in % of the file's peak |stress|; NAN when not predictable (a file
                     without a stretch column, or no stretch record left to fit) */
} deap_file_prediction;

/* Cross-validated prediction error of a fit (fit_cv.h). */
typedef struct deap_prediction_error {
  char method[64]; /* "leave-one-file-out"; empty = not computed */
  size_t n_files;
  deap_file_prediction per_file[DEAP_MAX_INPUTS];
  double worst_pct; /* largest per-file rms_pct (NAN if none) */
  double seconds;   /* wall time of the refits (report only, not in the parameter file) */
} deap_prediction_error;

/* A parameter set: the material plus what the fit knows about it. */
typedef struct deap_params {
  deap_material material;          /* values (Pa, -, s) */
  /* Standard errors (same units), NAN where not estimated. */
  double stderr_C[DEAP_YEOH_N];
  double stderr_g_inf;
  double stderr_g[DEAP_MAX_PRONY];
  double stderr_tau[DEAP_MAX_PRONY];

  /* Covariance of the fitted parameters, in physical units, ordered as names. */
  size_t n_fit_params;
  char names[DEAP_MAX_FIT_PARAMS][DEAP_NAME_LEN];   /* "C10", "g_1", "tau_1", "sigma0_<file#>" */
  double value[DEAP_MAX_FIT_PARAMS];
  double std_error[DEAP_MAX_FIT_PARAMS];
  double ci95_low[DEAP_MAX_FIT_PARAMS], ci95_high[DEAP_MAX_FIT_PARAMS];
  int identifiable[DEAP_MAX_FIT_PARAMS];           /* 0: flagged, do not trust the number */
  int at_bound[DEAP_MAX_FIT_PARAMS];               /* nonzero: sits on its bound */
  double covariance[DEAP_MAX_FIT_PARAMS * DEAP_MAX_FIT_PARAMS];
  double correlation[DEAP_MAX_FIT_PARAMS * DEAP_MAX_FIT_PARAMS];
  double condition_number;                        /* of J^T J, scaled columns */
  int has_covariance;

  /* Fit summary. */
  char backend[16];
  int iterations;
  char termination[128];
  int converged;
  double cost;                 /* 1/2 sum (weighted residual)^2 */
  double rms_Pa;               /* unweighted RMS over every row used */
  double r2;
  size_t n_observations;
  int dof;
  double residual_variance;    /* sum(weighted r^2) / dof */
  char prony_selection[512];   /* how the number of Prony terms was chosen, with scores */
  char warnings[1024];         /* identifiability and stability warnings, '; '-separated */
  deap_prediction_error prediction_error; /* leave-one-file-out (method empty: not computed) */

  deap_stability stability[DEAP_N_MODES];   /* over the fitted stretch range */
  deap_stability stability_check[DEAP_N_MODES]; /* over --check-range (range_max 0 = not run) */

  size_t n_inputs;
  deap_input_stat inputs[DEAP_MAX_INPUTS];
} deap_params;

/* A parameter set with every field empty/NAN and n_prony = 0. */
void deap_params_init(deap_params *p);

/* Serialise to a JSON document (caller frees with free()). NULL on out of memory. */
char *deap_params_to_json(const deap_params *p);

/* Write the parameter file atomically; refuses to replace an existing file unless overwrite. */
int deap_params_write(const char *path, const deap_params *p, int overwrite, deap_error *err);

/* Read a parameter file (this schema). Fills at least material and the standard errors and
 * covariance when present. Errors name the file and the JSON key. */
int deap_params_read(const char *path, deap_params *p, deap_error *err);

/* Parse a JSON text (label names it in messages). */
int deap_params_parse(const char *text, const char *label, deap_params *p, deap_error *err);

#ifdef __cplusplus
}
#endif
#endif
