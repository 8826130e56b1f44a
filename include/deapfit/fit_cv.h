/* deapfit: how well a fit predicts tests it was not fitted to (cross-validation by file). */
#ifndef DEAPFIT_FIT_CV_H
#define DEAPFIT_FIT_CV_H

#include "deapfit/error.h"
#include "deapfit/fit.h"
#include "deapfit/params.h"
#include "deapfit/record.h"

#ifdef __cplusplus
extern "C" {
#endif

/* The model's nominal stress (Pa) over every row of a record, as mat computes it (QLV with the
 * material's formulation and slack over the measured history; Yeoh, cut at 0 unless the slack
 * model is none, for a record without time and a material without Prony terms). pred (n rows,
 * may be NULL) receives the prediction; rms_Pa and rms_pct (may be NULL) the RMS error over all
 * rows in Pa and in % of the record's peak |stress|. Returns 0, or DEAP_EDATA for a record
 * without stretch (nothing to predict from) or without time when mat has Prony terms, DEAP_ENOMEM,
 * or deap_qlv_stress's status. */
int deap_predict_record(const deap_material *mat, const deap_record *rec, double *pred,
                        double *rms_Pa, double *rms_pct);

/* Leave-one-file-out prediction error of a fit: each record in turn is left out, the others are
 * refitted with the same options and term count, starting from the fitted values (folds on
 * opt->threads threads, 0 = one per CPU), and the left-out record is predicted over all its rows
 * with deap_predict_record. out->per_file[i] is record i's error (rms_pct NAN when it cannot be
 * predicted: no stretch column, or no record with stretch left to fit C). Needs at least two
 * records (DEAP_EINVAL otherwise). A fold whose refit fails makes the call fail with its status
 * and err naming the file left out. */
int deap_fit_prediction_error(const deap_record *const *records, size_t n_records,
                              const deap_fit_options *opt, const deap_params *fitted,
                              deap_prediction_error *out, deap_error *err);

#ifdef __cplusplus
}
#endif
#endif
