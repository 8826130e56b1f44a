/* deapfit: identification of Yeoh and Prony parameters from test records. */
#ifndef DEAPFIT_FIT_H
#define DEAPFIT_FIT_H

#include "deapfit/export.h"
#include "deapfit/error.h"
#include "deapfit/lsq.h"
#include "deapfit/params.h"
#include "deapfit/record.h"
#include <stdio.h>

#ifdef __cplusplus
extern "C" {
#endif

/* Which rows of a tensile record enter the fit. */
typedef enum deap_branch {
  DEAP_BRANCH_AUTO = 0,    /* loading for a purely hyperelastic fit, all with Prony terms */
  DEAP_BRANCH_LOADING = 1, /* from the start to the peak stretch (hyperelastic fit) */
  DEAP_BRANCH_ALL = 2      /* the whole history (needs the QLV model to mean anything) */
} deap_branch;

/* Residual weighting across files. */
typedef enum deap_weighting {
  DEAP_WEIGHT_AUTO = 0,  /* one file: ordinary least squares; several: 1/(stress range) each */
  DEAP_WEIGHT_NONE = 1,  /* ordinary least squares on nominal stress */
  DEAP_WEIGHT_RANGE = 2  /* 1/(stress range of the file) */
} deap_weighting;

/* Criterion for choosing the number of Prony terms. */
typedef enum deap_criterion {
  DEAP_CRIT_AICC = 0, /* Akaike with the small-sample correction */
  DEAP_CRIT_BIC = 1,  /* Bayesian information criterion */
  DEAP_CRIT_CV = 2    /* worst leave-one-file-out prediction error (needs two files or more;
                         fit_cv.h) */
} deap_criterion;

/* Progress callback: stage text and fraction done in [0,1]; return nonzero to cancel. */
typedef int (*deap_progress_fn)(const char *stage, double fraction, void *user_data);

#define DEAP_PRONY_AUTO (-1)

/* max_rows_per_file: the default, DEAP_MAX_ROWS_AUTO, fits every row. A term-count search
 * (DEAP_PRONY_AUTO with relaxation records) compares its candidates on at most
 * DEAP_MAX_ROWS_PRONY rows per file (each evaluation simulates the QLV history of every row), then
 * refits the chosen count on every row from that optimum, and the refit is the answer; the rows
 * of both are stated in the result (fit.rows of the parameter file). Any other value caps every
 * fit, search and answer alike (0 = every row). */
#define DEAP_MAX_ROWS_AUTO ((size_t)-1)
#define DEAP_MAX_ROWS_PRONY 4000
/* The smallest row cap the row selection can honour: it keeps the first row, the peak and rows
 * after the peak (a smaller nonzero cap is DEAP_EINVAL). */
#define DEAP_MIN_ROWS_PER_FILE 4
/* Ceiling of n_starts: every start is a full solve at every term count tried (DEAP_EINVAL above). */
#define DEAP_MAX_STARTS 64

/* deap_fit returns DEAP_ENOFIT (error.h) for a fit that explains nothing: R^2 of the rows used
 * <= 0 or undefined (constant stress), or a file whose stretch range is below
 * DEAP_MIN_STRETCH_RANGE. out is filled for diagnosis with every fitted parameter flagged not
 * identifiable and a warning saying why. */
#define DEAP_MIN_STRETCH_RANGE 1e-6

/* Fit options. Start from deap_fit_default_options(). */
typedef struct deap_fit_options {
  const char *backend;       /* "gsl", "ceres", "lm"; NULL (default) = "lm" for a purely
                                hyperelastic fit, "gsl" with Prony terms */
  deap_lsq_options lsq;      /* solver tolerances, Jacobian kind */
  deap_branch branch;        /* default auto */
  deap_weighting weighting;  /* default auto */
  int prony_terms;           /* DEAP_PRONY_AUTO: 1..prony_terms_max by criterion when relaxation
                                records are given, else none; 0 = none; N = fixed. Default auto */
  int prony_terms_max;       /* auto upper limit, default 6 */
  deap_criterion criterion;  /* default AICc */
  size_t max_rows_per_file;  /* 0 = all; else downsample each record to about this many rows;
                                default DEAP_MAX_ROWS_AUTO */
  double check_range_max;    /* > 1: also check Drucker stability on [1, this] */
  int n_starts;              /* Prony fits: starting points per term count, 1 to
                                DEAP_MAX_STARTS, default 1 (the variable-projection start); more
                                add shifted grid starts */
  deap_slack slack;          /* what a film does where the model would compress it (records with
                                a stretch history): default DEAP_SLACK_FILM; DEAP_SLACK_CUT is
                                the former tension_only */
  deap_formulation formulation; /* what the Prony series relaxes; default nominal */
  int prediction_error;      /* nonzero (default): with two files or more, the leave-one-file-out
                                prediction error of every file into out->prediction_error
                                (fit_cv.h) */
  int threads;               /* auto term search: term counts fitted at once on threads, 0 = one
                                per online CPU (default); results identical for any count */
  FILE *log;                 /* diagnostics (candidate scores, starts), NULL = silent */
  deap_progress_fn progress; /* NULL = none */
  void *progress_data;
} deap_fit_options;

DEAP_API deap_fit_options deap_fit_default_options(void);

/* Fit the model to the records (tensile and relaxation, any mix, at least one; the same data
 * twice, by sha256, is refused) and fill out (a set from deap_params_alloc, owned by the caller)
 * with values, covariance, statistics and flags. Returns 0, or a status with err set
 * (DEAP_ENOCONV when the solver did not converge, DEAP_ENOFIT when the fit explains nothing; out
 * is then still filled for diagnosis). */
DEAP_API int deap_fit(const deap_record *const *records, size_t n_records,
                      const deap_fit_options *opt, deap_params *out, deap_error *err);

/* deap_fit of tensile test files, each read in one streaming pass (deap_record_stream) and its
 * rows folded into the fit's QR factor as they arrive, so memory is flat in the row count
 * (kilobytes per file plus the 2 MiB read buffer). read_opts[i] reads paths[i] (kind must be
 * tensile). The same parameters as deap_record_read + deap_fit (up to rounding, see below), the
 * same file checks, sha256, branch (the loading branch, rows up to the peak stretch, unless
 * opt->branch is DEAP_BRANCH_ALL), weights and statistics. Rows after the current peak are folded
 * into a second factor that joins the loading branch if a higher peak follows; while such a dip
 * is under 128 rows the arithmetic is that of deap_fit, row for row (bit-identical), a longer
 * one is merged as a factor (equal to rounding, relative 1e-15). Only what needs no record: a
 * purely hyperelastic fit (opt->prony_terms 0 or DEAP_PRONY_AUTO), every row (max_rows_per_file
 * DEAP_MAX_ROWS_AUTO or 0), and one file unless opt->prediction_error is 0; DEAP_EINVAL
 * otherwise. summaries (n_files entries, may be NULL) receive what the reader learnt of each
 * file (its notes, say). A read failure is returned as deap_record_read returns it (err names
 * the file) and *bad_file (may be NULL) is set to that file's index; n_files when every file was
 * read. */
DEAP_API int deap_fit_stream(const char *const *paths, const deap_read_options *read_opts,
                             size_t n_files, const deap_fit_options *opt, deap_params *out,
                             deap_stream_summary *summaries, size_t *bad_file, deap_error *err);

/* The linear least-squares Yeoh solution (QR) on the rows deap_fit would use, with the same
 * weights: the exact oracle for a purely hyperelastic fit. C out in Pa. */
DEAP_API int deap_fit_yeoh_linear(const deap_record *const *records, size_t n_records,
                                  const deap_fit_options *opt, double C[DEAP_YEOH_N],
                                  deap_error *err);

/* Drucker stability scan of a Yeoh model on [range_min, range_max] in every mode. */
DEAP_API void deap_stability_scan(const double C[DEAP_YEOH_N], double range_min, double range_max,
                                  deap_stability out[DEAP_N_MODES]);

/* The model's nominal stress (Pa) over every row of a record, as mat computes it (QLV with the
 * material's formulation and slack over the measured history; Yeoh, cut at 0 unless the slack
 * model is none, for a record without time and a material without Prony terms). pred (n rows,
 * may be NULL) receives the prediction; rms_Pa and rms_pct (may be NULL) the RMS error over all
 * rows in Pa and in % of the record's peak |stress|. Returns 0, or DEAP_EDATA for a record
 * without stretch (nothing to predict from) or without time when mat has Prony terms, DEAP_ENOMEM,
 * or deap_qlv_stress's status. */
DEAP_API int deap_predict_record(const deap_material *mat, const deap_record *rec, double *pred,
                                 double *rms_Pa, double *rms_pct);

#ifdef __cplusplus
}
#endif
#endif
