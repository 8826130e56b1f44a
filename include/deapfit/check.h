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
 * ref has Prony terms, so records need a time column). Returns 0 or DEAP_EINVAL naming the
 * record the model cannot be evaluated on. */
DEAP_API int deap_check_records(const deap_param_dist *ref, const deap_record *const *records, size_t n,
                       const deap_check_options *opt, deap_check_report *rep, deap_error *err);

/* The report as JSON {"verdict", "criteria": [...], "parameters": [...]}; caller frees. */
DEAP_API char *deap_check_report_to_json(const deap_check_report *rep, const char *reference);

#ifdef __cplusplus
}
#endif
#endif
