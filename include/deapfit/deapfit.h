/* deapfit: identify Yeoh + Prony parameters of dielectric elastomer films from tensile and
 * relaxation tests, and simulate dielectric elastomer generator cycles. Umbrella header. */
#ifndef DEAPFIT_H
#define DEAPFIT_H

#include "deapfit/check.h"
#include "deapfit/dma.h"
#include "deapfit/error.h"
#include "deapfit/fe_export.h"
#include "deapfit/fit.h"
#include "deapfit/io.h"
#include "deapfit/lsq.h"
#include "deapfit/measure.h"
#include "deapfit/model.h"
#include "deapfit/params.h"
#include "deapfit/record.h"
#include "deapfit/sim.h"
#include "deapfit/synth.h"
#include "deapfit/uncertainty.h"
#include "deapfit/version.h"

#endif
