/* Private: the QLV model's two stages, for callers that evaluate many Prony sets on one elastic
 * shape (the fit's Prony start, fit_start.c): the relaxed stress that drives the recursion is
 * computed once, each set's history from it. deap_qlv_stress(mat, ...) with mat->slack =
 * DEAP_SLACK_NONE equals deap__qlv_driver followed by deap__qlv_history, bit for bit. */
#ifndef DEAP_QLV_INTERNAL_H
#define DEAP_QLV_INTERNAL_H

#include "deapfit/model.h"

#include <stddef.h>

/* The driver of n rows (Pa): the nominal Yeoh stress of mat's C at each stretch, or the Cauchy
 * stress l Pe (mat->formulation). Returns 0 or DEAP_EINVAL. */
int deap__qlv_driver(const deap_material *mat, deap_mode mode, const double *stretch, size_t n,
                     double *driver);

/* On entry stress holds the driver, on return the QLV history of mat's Prony terms (nominal
 * stress, Pa; divided by the stretch for the Cauchy formulation); no slack model. Returns 0,
 * DEAP_EINVAL on a non-increasing time step or invalid Prony terms. */
int deap__qlv_history(const deap_material *mat, const double *time, const double *stretch, size_t n,
                      double *stress);

#endif
