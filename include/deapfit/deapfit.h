/* deapfit: identify Yeoh + Prony parameters of dielectric elastomer films from tensile and
 * relaxation tests, and simulate dielectric elastomer generator cycles. Umbrella header. */
#ifndef DEAPFIT_H
#define DEAPFIT_H

#include "deapfit/error.h"
#include "deapfit/fit.h"
#include "deapfit/fit_cv.h"
#include "deapfit/io.h"
#include "deapfit/lsq.h"
#include "deapfit/model.h"
#include "deapfit/params.h"
#include "deapfit/record.h"
#include "deapfit/sim.h"
#include "deapfit/synth.h"

/* Library version string, e.g. "0.1.0". */
const char *deap_version(void);

#endif
