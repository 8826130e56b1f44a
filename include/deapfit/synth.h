/* deapfit: virtual tests generated from a material, the ground truth for tests and samples. */
#ifndef DEAPFIT_SYNTH_H
#define DEAPFIT_SYNTH_H

#include "deapfit/export.h"
#include "deapfit/error.h"
#include "deapfit/model.h"
#include "deapfit/record.h"

#ifdef __cplusplus
extern "C" {
#endif

/* Test protocols. */
typedef enum deap_protocol {
  DEAP_PROTO_TENSILE = 0,    /* ramp 1 -> stretch_max at constant stretch rate */
  DEAP_PROTO_RELAXATION = 1, /* ramp to stretch_max in ramp_time, hold for hold_time */
  DEAP_PROTO_CYCLIC = 2      /* load to stretch_max and unload to 1 at +-rate, n_cycles times */
} deap_protocol;

typedef struct deap_synth_options {
  deap_protocol protocol;
  deap_mode mode;
  double stretch_max;   /* -, > 1 */
  double rate;          /* 1/s, stretch rate of ramps (tensile, cyclic) */
  double ramp_time;     /* s (relaxation) */
  double hold_time;     /* s (relaxation) */
  int n_cycles;         /* cyclic, default 1 */
  size_t n_points;      /* rows, default 200 */
  double noise_rel;     /* Gaussian noise sd as a fraction of the peak stress; 0 = none */
  unsigned long seed;   /* noise seed */
  int omit_stretch;     /* relaxation: write no stretch column (an ideal step at t = 0, the
                           stress then is P(l_max) G(t)) */
} deap_synth_options;

DEAP_API deap_synth_options deap_synth_default_options(void);

/* Generate a record (QLV if the material has Prony terms, with its formulation and slack model).
 * Caller frees with deap_record_free. */
DEAP_API int deap_synth(const deap_material *mat, const deap_synth_options *opt, deap_record **out,
                        deap_error *err);

/* Write a record as CSV ("time [s],stretch [-],stress [Pa]", %.17g) atomically. */
DEAP_API int deap_record_write_csv(const char *path, const deap_record *rec, int overwrite,
                                   deap_error *err);

#ifdef __cplusplus
}
#endif
#endif
