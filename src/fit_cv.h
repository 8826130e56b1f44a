/* deapfit (private): how well a fit predicts tests it was not fitted to (cross-validation by
 * file). deap_predict_record is public (deapfit/fit.h). */
#ifndef DEAP_FIT_CV_H
#define DEAP_FIT_CV_H

#include "deapfit/error.h"
#include "deapfit/fit.h"
#include "deapfit/params.h"
#include "deapfit/record.h"
#include "params_internal.h"


/* Leave-one-file-out prediction error of a fit: each record in turn is left out, the others are
 * refitted with the same options and term count, starting from the fitted values (folds on
 * opt->threads threads, 0 = one per CPU), and the left-out record is predicted over all its rows
 * with deap_predict_record. out->per_file[i] is record i's error (rms_pct NAN when it cannot be
 * predicted: no stretch column, or no record with stretch left to fit C). Needs at least two
 * records (DEAP_EINVAL otherwise). A fold whose refit fails makes the call fail with its status
 * and err naming the file left out. */
int deap__fit_prediction_error(const deap_record *const *records, size_t n_records,
                              const deap_fit_options *opt, const deap_params *fitted,
                              deap_prediction_error *out, deap_error *err);

#endif
