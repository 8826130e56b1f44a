/* Private pieces of the QLV model (src/qlv.c):
 *  - for the simulator's film (src/sim*.c, src/annulus.c), which integrates it step by step, so
 *    that both use one definition of the formulation and of the slack film;
 *  - for callers that evaluate many Prony sets on one elastic shape (the fit's Prony start,
 *    fit_start.c): the relaxed stress that drives the recursion is computed once, each set's
 *    history from it. deap_qlv_stress(mat, ...) with mat->slack = DEAP_SLACK_NONE equals
 *    deap__qlv_driver_rows followed by deap__qlv_history, bit for bit. */
#ifndef DEAP_QLV_INTERNAL_H
#define DEAP_QLV_INTERNAL_H

#include "deapfit/model.h"

#include <stddef.h>

/* The driver of n rows (Pa): the nominal Yeoh stress of mat's C at each stretch, or the Cauchy
 * stress l Pe (mat->formulation). Returns 0 or DEAP_EINVAL. */
int deap__qlv_driver_rows(const deap_material *mat, deap_mode mode, const double *stretch,
                          size_t n, double *driver);

/* On entry stress holds the driver, on return the QLV history of mat's Prony terms (nominal
 * stress, Pa; divided by the stretch for the Cauchy formulation); no slack model. Returns 0,
 * DEAP_EINVAL on a non-increasing time step or invalid Prony terms. */
int deap__qlv_history(const deap_material *mat, const double *time, const double *stretch, size_t n,
                      double *stress);

/* The stress the Prony series relaxes at stretch l, from the nominal elastic stress Pe and its
 * derivative dPe = dPe/dl: Pe itself (nominal-stress QLV) or the Cauchy stress l Pe (model.md
 * section 2, FE-consistent variant). *dD (may be NULL) receives its derivative in l. */
double deap__qlv_driver(deap_formulation form, double l, double Pe, double dPe, double *dD);

/* The nominal stress at stretch l of a relaxed stress s of the formulation's kind (the inverse
 * map of deap__qlv_driver: s itself, or s / l). */
double deap__qlv_nominal(deap_formulation form, double l, double s);

/* The slack film's driver for one step of the recursion. The step gives the stress (of the
 * formulation's kind) D x + N for a new driver x, with slope D = g_inf + sum g_k b_k >= 0; se is
 * the grip's driver. Where D se + N < 0 the film is slack (*slack = 1) and its driver is the one
 * at which the stress vanishes, -N / D (se itself when D = 0: then the stress is only cut);
 * else it is se. */
double deap__qlv_film_driver(double se, double N, double D, int *slack);

#endif
