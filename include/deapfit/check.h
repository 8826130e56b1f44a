/* deapfit: checking a batch of film against a reference parameter set (literature or an earlier
 * batch). Two forms: model against model (stress curves, relaxation function, a scene's energy,
 * each against the combined uncertainty band) and the QA lab's form (the reference model's
 * prediction of the batch's measured tests against the measurements). Units SI. */
#ifndef DEAPFIT_CHECK_H
#define DEAPFIT_CHECK_H

#include "deapfit/export.h"
#include "deapfit/record.h"
#include "deapfit/sim.h"
#include "deapfit/uncertainty.h"

#ifdef __cplusplus
extern "C" {
#endif

/* Verdicts, ordered by severity (the exit status of `deapfit check`). */
typedef enum deap_verdict { DEAP_PASS = 0, DEAP_WARN = 1, DEAP_FAIL = 2 } deap_verdict;

/* "PASS", "WARN", "FAIL". */
DEAP_API const char *deap_verdict_name(deap_verdict v);

/* Options. Start from deap_check_default_options(). */
typedef struct deap_check_options {
  double z_warn;        /* model form: WARN above this many combined standard deviations (2) */
  double z_fail;        /* model form: FAIL above this (3) */
  double model_tol;     /* relative model tolerance added in quadrature to each band (0.10; most
                           literature sets give no uncertainty) */
  double rms_warn;      /* QA form: WARN above this relative RMS deviation ||pred - meas|| /
                           ||meas|| (0.15) */
  double rms_fail;      /* QA form: FAIL above this (0.30) */
  double stretch_max;   /* curves from 1 to this; 0 = the batch's largest tested stretch (2 if
                           unknown) */
  double relax_t_min_s, relax_t_max_s; /* relaxation function compared over these times (1, 1800) */
  const deap_scene *scene; /* scene of the energy criterion; NULL = the default scene */
  double ref_stretch_max;  /* > 1: the reference is valid to this stretch only (a literature set's
                              "valid_for"): curves end there, records reaching beyond are not
                              compared; 0 = not restricted */
  unsigned ref_modes;      /* bit (1u << mode) for each mode the reference is valid in; 0 = every
                              mode. Curves and records in other modes are not compared */
} deap_check_options;

DEAP_API deap_check_options deap_check_default_options(void);

#define DEAP_CHECK_MAX_CRIT 36 /* 32 measured files + 4 model criteria */

/* One criterion. */
typedef struct deap_check_criterion {
  char name[64];        /* "uniaxial stress", "equibiaxial stress", "relaxation function",
                           "scene energy", or "prediction of <file>" */
  double metric;        /* model form: max |difference| / band; QA form: relative RMS */
  double warn, fail;    /* thresholds applied */
  deap_verdict verdict;
  char detail[256];     /* where the largest difference sits, with units */
} deap_check_criterion;

/* Parameters shown side by side (not deciding: they are correlated). */
typedef struct deap_check_param {
  char name[16];
  double batch, batch_sd, ref, ref_sd; /* NAN sd = not given */
  int batch_flagged, ref_flagged;      /* the fit flagged it (not identifiable, on a bound) */
} deap_check_param;

typedef struct deap_check_report {
  size_t n_criteria;
  deap_check_criterion crit[DEAP_CHECK_MAX_CRIT];
  size_t n_params;
  deap_check_param param[DEAP_YEOH_N + 1]; /* C10, C20, C30, g_inf */
  deap_verdict verdict;  /* the worst criterion */
} deap_check_report;

/* Model form: batch against ref (both distributions, e.g. from deap_uq_noise_only or the
 * bootstrap). Returns 0, or a simulation status when the scene cannot be simulated on either. */
DEAP_API int deap_check_models(const deap_param_dist *batch, const deap_param_dist *ref,
                      const deap_check_options *opt, deap_check_report *rep, deap_error *err);

/* QA form: ref's prediction of each record's measured stress (its own stretch history; QLV when
 * ref has Prony terms, so records need a time column), records outside opt's ref_modes and
 * ref_stretch_max left out. Returns 0 or DEAP_EINVAL naming the record the model cannot be
 * evaluated on, or saying that no record is inside the reference's valid range. */
DEAP_API int deap_check_records(const deap_param_dist *ref, const deap_record *const *records, size_t n,
                       const deap_check_options *opt, deap_check_report *rep, deap_error *err);

/* The report as JSON {"verdict", "criteria": [...], "parameters": [...]}; caller frees. */
DEAP_API char *deap_check_report_to_json(const deap_check_report *rep, const char *reference);


/* ---------------------------------------------------------------------------------------------
 * A reference built from the replicate specimens of an approved batch (check_reference.c), and a
 * new batch checked against it (check_qa.c). Every measure is a signed log ratio of measured to
 * predicted stress, so a uniform stress factor k moves it by ln k whatever the rate or stretch,
 * and both signs are judged alike. */

#define DEAP_REF_MAX_SPECIMENS 32
#define DEAP_REF_N_MEASURES 2
#define DEAP_REF_N_TIMES 3
#define DEAP_REF_MAX_GROUPS 8

/* The measures. */
typedef enum deap_ref_measure_id {
  DEAP_MEASURE_LOADING = 0, /* every file: median of ln(P measured / P predicted) over the
                               constant-rate loading rows (a tensile test's loading branch, a
                               relaxation test's ramp) with stretch in the reference's window
                               [stretch_min, loading_stretch_hi] */
  DEAP_MEASURE_RATIO = 1    /* relaxation files: mean over the stated hold times T of
                               ln(R measured / R predicted), R = P(hold start + T) / P(hold start):
                               the shape of the relaxation, blind to a uniform stress factor */
} deap_ref_measure_id;

/* Options of the reference and of the check against it. Start from
 * deap_reference_default_options(). */
typedef struct deap_reference_options {
  double stretch_min;     /* loading rows below this stretch are not used (1.1: the stress there
                             is a few kPa, its log ratio dominated by the load-cell offset) */
  double rate_tol;        /* relative: a batch rate within [min / (1 + tol), max * (1 + tol)] of
                             the reference's rates of that protocol is covered (0.15) */
  double level_tol;       /* relative: a relaxation hold stretch within the reference's levels
                             widened by this is covered (0.02) */
  double hold_times_s[DEAP_REF_N_TIMES]; /* s after hold start (10, 100, 1000) */
  double assumed_sd;      /* log units: the specimen scatter assumed for a measure whose
                             reference has fewer than min_specimens (0.03, the top of the 1.4-
                             3.9 % measured on the shared VHB 4910 files, stated in the report) */
  size_t min_specimens;   /* at least this many specimens to estimate a scatter (3) */
  double z_warn, z_fail;  /* band multiples: two-sided normal false-alarm rates 5 % and 0.27 %
                             (1.959964, 3) */
} deap_reference_options;

DEAP_API deap_reference_options deap_reference_default_options(void);

/* One specimen of a reference, or of a batch being checked. */
typedef struct deap_ref_specimen {
  char label[64];         /* the file's base name */
  char content_sha256[65]; /* SHA-256 of the parsed numbers (time, stretch, stress as IEEE
                              doubles, row by row; a missing column hashes as NaN), so the same
                              data re-exported has the same hash */
  deap_test_kind kind;
  deap_mode mode;
  double rate_per_s;      /* median |d stretch / dt| over the loading rows (1/s) */
  double stretch_peak;    /* peak stretch */
  double stretch_hi;      /* the loading measure used rows up to this stretch */
  double hold_s;          /* relaxation: duration of the hold (s); NAN for tensile files */
  double measure[DEAP_REF_N_MEASURES]; /* NAN where not applicable or not covered */
  char note[128];         /* why a measure is not covered, empty otherwise */
} deap_ref_specimen;

/* Specimens of one protocol at one rate. */
typedef struct deap_ref_group {
  double rate_per_s;      /* mean of the group's rates */
  double stretch_lo, stretch_hi; /* the stretch range its measure spans */
  size_t n;
  double mean, sd;        /* of the measure over the group; sd NAN with one specimen */
} deap_ref_group;

/* The scatter of one measure. */
typedef struct deap_ref_scatter {
  size_t n;               /* specimens */
  size_t n_groups;
  deap_ref_group group[DEAP_REF_MAX_GROUPS]; /* by rate, ascending */
  double sd;              /* log units: pooled within-group standard deviation, or the assumed one */
  double dof;             /* degrees of freedom of sd (sum of n_g - 1); 0 when assumed */
  int assumed;            /* nonzero: too few specimens, sd = options.assumed_sd */
  char how[256];          /* how sd was obtained, in words */
} deap_ref_scatter;

/* A reference: the model fitted to the approved batch, what it covers and its measured scatter. */
typedef struct deap_reference {
  deap_material material;  /* the fitted model (the prediction of every protocol) */
  deap_reference_options options;
  size_t n_specimens;
  deap_ref_specimen specimen[DEAP_REF_MAX_SPECIMENS];
  deap_ref_scatter scatter[DEAP_REF_N_MEASURES];
  /* coverage */
  int modes_tested[DEAP_N_MODES]; /* nonzero for each mode a file of the reference was in */
  double loading_rate_min, loading_rate_max;  /* 1/s, every file's loading (the loading measure
                                                 judges rates in between, interpolating the rate
                                                 groups' means in ln rate) */
  double tensile_rate_min, tensile_rate_max;  /* 1/s; NAN without tensile files */
  double tensile_stretch_max;                 /* largest peak stretch of the tensile files */
  double loading_stretch_hi;                  /* the loading measure's window is [stretch_min,
                                                 this]: the smallest peak, so every reference
                                                 specimen spans the same stretches */
  double ramp_rate_min, ramp_rate_max;        /* relaxation ramps, 1/s; NAN without */
  double relax_stretch_min, relax_stretch_max; /* hold stretch levels */
  double relax_hold_min_s;                    /* shortest hold (hold times are judged up to it) */
} deap_reference;

/* The measures of one record against mat: fills s (label, hash, rate, peak, hold, measure[]).
 * The loading measure uses rows up to stretch_hi (<= 1: the peak), the ratio hold times up to
 * hold_max_s (and the record's hold). Returns 0, or DEAP_EDATA naming the record when it has no
 * time or stretch column, DEAP_ENOMEM, or the prediction's status. */
DEAP_API int deap_ref_specimen_measure(const deap_material *mat, const deap_record *rec,
                                       const deap_reference_options *opt, double stretch_hi,
                                       double hold_max_s, deap_ref_specimen *s, deap_error *err);

/* The smallest uniform stress change (relative, > 0) the check flags at z band multiples on
 * measure m for a batch of n specimens: exp(z sd sqrt(1/n + 1/n_ref)) - 1 (n_ref: the
 * reference's specimens of that measure). NAN for the ratio measure (blind to it) or a measure
 * the reference has no specimen of. */
DEAP_API double deap_reference_detection_limit(const deap_reference *ref, deap_ref_measure_id m,
                                               size_t n, double z);

/* The reference from an approved batch: its model mat (the fit of those records, e.g. by
 * deap_fit), the measures of every record against it, their scatter and the coverage. 1 to
 * DEAP_REF_MAX_SPECIMENS records, each with a time column and a stretch history. Returns 0 or
 * DEAP_EINVAL / DEAP_EDATA naming the record. */
DEAP_API int deap_reference_build(const deap_material *mat, const deap_record *const *records,
                                  size_t n, const deap_reference_options *opt,
                                  deap_reference *ref, deap_error *err);

/* The reference as a deapfit.reference/1 JSON document; model_json: the fitted parameter file's
 * JSON text (deapfit.params/1), embedded as "model"; command_json: a JSON array of the command's
 * arguments (NULL = none). Caller frees; NULL when out of memory or model_json is not JSON. */
DEAP_API char *deap_reference_to_json(const deap_reference *ref, const char *model_json,
                                      const char *command_json);

/* Read a deapfit.reference/1 file into ref. Returns 0, DEAP_EIO, or DEAP_EPARSE naming the
 * file and the member that is wrong. */
DEAP_API int deap_reference_read(const char *path, deap_reference *ref, deap_error *err);

/* Verdict of one measure of a batch against the reference. */
typedef struct deap_qa_criterion {
  char name[64];
  size_t n;               /* batch specimens judged */
  size_t n_not_covered;   /* batch specimens this measure could not judge (outside coverage) */
  int covered;            /* zero: no specimen covered; verdict PASS and not judged */
  double batch_mean;      /* mean over the batch of (measure - reference group mean), log units */
  double band_sd;         /* sd of batch_mean under the reference: sd sqrt(1/n + ref part) */
  double warn, fail;      /* |batch_mean| thresholds: z_warn, z_fail x band_sd */
  double detect_warn, detect_fail; /* smallest uniform stress factor change flagged (relative,
                             e.g. 0.045 = 4.5 %); NAN for a measure blind to it */
  deap_verdict verdict;
  char source[256];       /* where the thresholds come from */
  char detail[256];
} deap_qa_criterion;

typedef struct deap_qa_report {
  size_t n_specimens;
  deap_ref_specimen specimen[DEAP_REF_MAX_SPECIMENS];
  deap_qa_criterion crit[DEAP_REF_N_MEASURES];
  deap_verdict verdict;   /* the worst covered criterion; PASS when nothing is covered, with
                             covered_any 0 */
  int covered_any;
} deap_qa_report;

/* The batch's records against the reference: each record's measures against the reference
 * model's prediction of its own history, only where the reference covers it (mode, rate, stretch
 * range, hold level and times); per measure the batch mean against the band. Returns 0, or
 * DEAP_EINVAL (count, no time column) naming the record. */
DEAP_API int deap_check_against(const deap_reference *ref, const deap_record *const *records,
                                size_t n, deap_qa_report *rep, deap_error *err);

/* The report as JSON {"schema": "deapfit.qa/1", "verdict", "criteria", "specimens"}; caller frees. */
DEAP_API char *deap_qa_report_to_json(const deap_qa_report *rep, const char *reference);

/* ---------------------------------------------------------------------------------------------
 * Control chart across batches (check_history.c): each batch's measure (its batch mean against
 * the reference) in time order, an individual point flagged beyond the FAIL limit, and drift
 * flagged by an EWMA E_i = lambda m_i + (1 - lambda) E_(i-1), E_0 = 0, beyond limit x its exact
 * standard deviation: Var E_i = sum_j c_j^2 vb_j + (sum_j c_j sqrt(vr_j))^2, c_j = lambda
 * (1 - lambda)^(i - j), vb_j = sd^2 / n_j the batch's own variance and vr_j the rest of its band
 * (the reference means' error, common to every batch, so it does not average out). */

#define DEAP_HISTORY_MAX 256

typedef struct deap_ewma_options {
  double lambda; /* weight of the newest batch (0.2) */
  double limit;  /* drift flagged beyond this many standard deviations of the EWMA (3) */
} deap_ewma_options;

DEAP_API deap_ewma_options deap_ewma_default_options(void);

typedef struct deap_history_point {
  int covered;          /* zero: the batch has no covered specimen of this measure (skipped) */
  double mean;          /* the batch mean (deap_qa_criterion.batch_mean), log units */
  double point_limit;   /* |mean| above this is an individual out-of-limit point (the FAIL limit) */
  double ewma, ewma_limit; /* the EWMA after this batch and its limit */
  int flag_point, flag_drift;
} deap_history_point;

typedef struct deap_history {
  size_t n;                     /* batches */
  deap_ewma_options options;
  deap_history_point pt[DEAP_HISTORY_MAX][DEAP_REF_N_MEASURES];
  size_t first_flag[DEAP_REF_N_MEASURES]; /* 1-based batch of the first flag (point or drift); 0 = none */
  size_t first_drift[DEAP_REF_N_MEASURES]; /* the same for the EWMA's drift flag alone */
} deap_history;

/* The chart of n batch reports (from deap_check_against on the same reference, in time order).
 * Returns 0 or DEAP_EINVAL (n above DEAP_HISTORY_MAX, lambda outside (0, 1], limit <= 0). */
DEAP_API int deap_qa_history(const deap_reference *ref, const deap_qa_report *const *reports, size_t n,
                             const deap_ewma_options *opt, deap_history *h, deap_error *err);

/* ---------------------------------------------------------------- published curves
 * "Is this batch within the published range of VHB 4910?" against a literature set made of
 * curves (e.g. datasets/literature/hossain2012-curves/, read with deap_record_read_set). At each
 * published loading rate (a curve's rate: the median stretch rate of its loading branch) and at
 * stretch 1.2, 1.3, ... up to each batch curve's peak, the loading-branch stresses of the
 * published curves at that rate that reach the stretch (at least two, linear interpolation)
 * give their geometric mean and their spread; a batch curve within rate_tol of the rate is
 * compared there as ln(batch stress / published geometric mean). The measure is the median of
 * these log ratios over every point compared; the band is z times sigma_pub, the pooled
 * within-point standard deviation of ln stress among the published specimens (over the same
 * points: specimen scatter and digitisation error together). A specimen-to-population band: it
 * does not shrink with the batch's size, since the question is whether the batch looks like
 * one of the published specimens. Batch curves at another rate, or at stretches no two
 * published curves reach, are not covered (never judged by extrapolation). */
typedef struct deap_curve_check_options {
  double rate_tol;      /* relative: a batch curve's rate matches a published one within it (0.15) */
  double z_warn, z_fail; /* the band in sigma_pub: WARN beyond 2, FAIL beyond 3 */
} deap_curve_check_options;

DEAP_API deap_curve_check_options deap_curve_check_default_options(void);

typedef struct deap_curve_check {
  deap_curve_check_options options;
  int covered;              /* zero: no point compared; verdict PASS and not judged */
  size_t n_published;       /* published curves given */
  size_t n_batch_curves;    /* batch curves compared at one point or more */
  size_t n_points;          /* (batch curve, stretch) points compared */
  size_t dof_pub;           /* degrees of freedom of sigma_pub */
  double sigma_pub;         /* pooled sd of ln stress among the published curves */
  double median_log_ratio;  /* the measure: median ln(batch / published geometric mean) */
  double worst_log_ratio;   /* the point farthest from the published mean (signed) */
  double warn, fail;        /* |median_log_ratio| limits: z_warn, z_fail times sigma_pub */
  double stretch_lo, stretch_hi; /* stretches compared */
  deap_verdict verdict;
} deap_curve_check;

/* The batch's curves against the published curves pub. Returns 0 (out filled, covered or not),
 * DEAP_EINVAL (NULL arguments, bad options) or DEAP_ENOMEM. */
DEAP_API int deap_check_against_curves(const deap_record *const *pub, size_t n_pub,
                                       const deap_record *const *batch, size_t n_batch,
                                       const deap_curve_check_options *opt, deap_curve_check *out,
                                       deap_error *err);

#ifdef __cplusplus
}
#endif
#endif
