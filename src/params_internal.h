/* The layout of the parameter set behind the opaque deap_params of deapfit/params.h. Private:
 * the library and the in-tree CLI, tests and tools include it; an embedder uses the getters. */
#ifndef DEAP_PARAMS_INTERNAL_H
#define DEAP_PARAMS_INTERNAL_H

#include "deapfit/params.h"

#ifdef __cplusplus
extern "C" {
#endif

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

/* How well a fit predicts one of its files when that file is left out of it. */
typedef struct deap_file_prediction {
  char path[512];
  double rms_Pa;  /* RMS of (predicted - measured) nominal stress over all the file's rows */
  double rms_pct; /* the same in % of the file's peak |stress|; NAN when not predictable (a file
                     without a stretch column, or no stretch record left to fit) */
  int converged;  /* the refit reached its optimum (0: the prediction is that of a stopped fit;
                     the parameter file then carries "converged": false and "termination") */
  int iterations; /* the refit's backend iterations (report only) */
  long passes;    /* its passes over every row (report only) */
  double cost;    /* its final cost, 1/2 sum (weighted residual)^2 (report only) */
  char termination[160]; /* why the refit stopped */
} deap_file_prediction;

/* Cross-validated prediction error of a fit (src/fit_cv.h). */
typedef struct deap_prediction_error {
  char method[64]; /* "leave-one-file-out"; empty = not computed */
  size_t n_files;
  deap_file_prediction per_file[DEAP_MAX_INPUTS];
  double worst_pct; /* largest per-file rms_pct (NAN if none) */
  double seconds;   /* wall time of the refits (report only, not in the parameter file) */
} deap_prediction_error;

/* Which rows a fit used (deap_fit): under the default row cap the term-count search runs on at
 * most DEAP_MAX_ROWS_PRONY rows per file and the chosen count is refitted on every row from the
 * search's optimum; that refit is the answer. */
typedef struct deap_fit_rows {
  size_t available;   /* rows of every file's branch before any cap */
  size_t search_used; /* rows the term-count search fitted; 0 = no search (a fixed term count) */
  size_t search_cap;  /* its cap per file (0 = every row) */
  size_t final_used;  /* rows of the fit that is the answer (n_observations) */
  size_t final_cap;   /* its cap per file (0 = every row) */
  double search_C10;  /* C10 of the search's optimum at the chosen count (Pa) when the answer was
                         refitted on more rows; NAN otherwise */
  double search_cost; /* that optimum's cost (its own rows); NAN otherwise */
} deap_fit_rows;

/* A parameter set: the material plus what the fit knows about it. */
struct deap_params {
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
  char prony_selection[2048];  /* how the number of Prony terms was chosen, with scores and
                                  why a count was set aside */
  deap_fit_rows rows;          /* rows of the search and of the final fit */
  char warnings[1024];         /* identifiability and stability warnings, '; '-separated */
  deap_prediction_error prediction_error; /* leave-one-file-out (method empty: not computed) */

  deap_stability stability[DEAP_N_MODES];   /* over the fitted stretch range */
  deap_stability stability_check[DEAP_N_MODES]; /* over --check-range (range_max 0 = not run) */

  size_t n_inputs;
  deap_input_stat inputs[DEAP_MAX_INPUTS];
};

#ifdef __cplusplus
}
#endif
#endif
