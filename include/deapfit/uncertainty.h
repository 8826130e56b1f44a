/* deapfit: uncertainty of the generator's outputs. A parameter distribution (centre, covariance,
 * how it was obtained) is propagated through deap_simulate to every scene output by the delta
 * method and by Monte Carlo; the real-data covariance comes from a linearised bootstrap over test
 * files and blocks of each file's history (residuals of a real fit are model error, strongly
 * autocorrelated: the fit's iid covariance is only the noise part). Units SI, as sim.h. */
#ifndef DEAPFIT_UNCERTAINTY_H
#define DEAPFIT_UNCERTAINTY_H

#include "deapfit/export.h"
#include "deapfit/error.h"
#include "deapfit/fit.h"
#include "deapfit/model.h"
#include "deapfit/params.h"
#include "deapfit/record.h"
#include "deapfit/sim.h"
#include <stddef.h>

#ifdef __cplusplus
extern "C" {
#endif

/* Material parameters at most: C10, C20, C30, g_1, tau_1, ..., g_8, tau_8. */
#define DEAP_UQ_MAX_P (DEAP_YEOH_N + 2 * DEAP_MAX_PRONY)

/* How a parameter covariance was obtained. */
typedef enum deap_uq_method {
  DEAP_UQ_NOISE_ONLY = 0,     /* "noise-only": the fit's covariance, iid residuals assumed */
  DEAP_UQ_BLOCK_BOOTSTRAP = 1 /* "block-bootstrap": linearised two-level bootstrap over files and
                                 contiguous blocks of each file's history */
} deap_uq_method;

/* Name of a method ("noise-only", "block-bootstrap"). */
DEAP_API const char *deap_uq_method_name(deap_uq_method m);

/* A distribution of the material parameters. Order as deap_material_n_params (C10, C20, C30,
 * g_1, tau_1, ...); units Pa, -, s. A parameter with zero variance is held at its value. */
typedef struct deap_param_dist {
  deap_material material;                            /* centre */
  size_t n;                                          /* 3 + 2 n_prony */
  double covariance[DEAP_UQ_MAX_P * DEAP_UQ_MAX_P];  /* n x n, row-major, stride DEAP_UQ_MAX_P */
  double tau_window_s[2];     /* the window the fit kept tau in; NAN = unknown (tau > 0 only) */
  double fitted_stretch_max[DEAP_N_MODES]; /* largest stretch tested per mode; NAN = not tested */
  deap_uq_method method;
  int n_replicates;           /* bootstrap replicates (0 for noise-only) */
  int blocks_per_file;        /* bootstrap blocks of each history (0 for noise-only) */
  char note[512];             /* what was held fixed or could not be estimated */
  int flagged[DEAP_UQ_MAX_P]; /* nonzero: the fit flagged parameter i not identifiable or on its
                                 bound (its number is not to be trusted; 0 when unknown) */
} deap_param_dist;

/* Name of parameter i of a material ("C10", "g_1", "tau_1", ...) into buf (size n); returns buf. */
DEAP_API char *deap_uq_param_name(size_t i, char *buf, size_t n);

/* The noise-only distribution from a parameter set's covariance (the fit's, or a file's).
 * Parameters without a finite variance are held fixed and named in note. Returns 0, or
 * DEAP_EINVAL when the set has no Yeoh constants. */
DEAP_API int deap_uq_noise_only(const deap_params *p, deap_param_dist *out, deap_error *err);

/* The distribution of a parameter file: its "covariance_bootstrap" block when present (the block
 * bootstrap the fit's command stored: method, covariance and tau window as the main command used
 * them, so `deapfit simulate` reproduces the main command's interval), else deap_uq_noise_only;
 * the tested stretch range from its "inputs". Returns 0 or the reader's status; DEAP_EPARSE for
 * a malformed "covariance_bootstrap" (err names the file and key). */
DEAP_API int deap_uq_dist_read(const char *path, deap_param_dist *out, deap_error *err);

/* A distribution as a JSON object text: {"method", "label", "replicates", "blocks_per_file",
 * "note", "names", "stderr", "covariance" (n x n), "tau_window_s", "unit"}, reals to 17 digits.
 * The CLI stores the block bootstrap's in the parameter file under "covariance_bootstrap" (beside
 * the fit's noise-only "covariance"), which deap_uq_dist_read prefers. Caller frees; NULL on OOM. */
DEAP_API char *deap_uq_dist_to_json(const deap_param_dist *d);

/* Options of the bootstrap covariance. Start from deap_bootstrap_default_options(). */
typedef struct deap_bootstrap_options {
  int n_replicates;     /* default 2000 (each is a small linear solve, not a refit) */
  int blocks_per_file;  /* contiguous blocks of each file's history, default 8 */
  unsigned long seed;   /* default 1 */
} deap_bootstrap_options;

DEAP_API deap_bootstrap_options deap_bootstrap_default_options(void);

/* Covariance that holds for correlated residuals: from the fitted parameters p and the records
 * the fit used (same order as p->inputs), per-row residuals and Jacobians (deap_qlv_stress) are
 * summed into normal-equation pieces per block; each replicate draws an Exp(1) weight per file
 * and per block, and the Gauss-Newton step of the reweighted problem from the fit is its
 * parameter deviation. Returns 0, DEAP_EINVAL (mismatched records, no Yeoh constants),
 * DEAP_ENOMEM, DEAP_ESOLVER (singular normal equations). */
DEAP_API int deap_uq_block_bootstrap(const deap_params *p, const deap_record *const *records,
                            size_t n_records, const deap_bootstrap_options *opt,
                            deap_param_dist *out, deap_error *err);

/* The scene outputs propagated. */
enum deap_uq_output_id {
  DEAP_UQ_ENERGY_CONVERTED = 0, /* "energy_converted_J" */
  DEAP_UQ_ENERGY_HARVESTED = 1, /* "energy_harvested_J" */
  DEAP_UQ_CMAX = 2,             /* "capacitance_max_F" */
  DEAP_UQ_CMIN = 3,             /* "capacitance_min_F" */
  DEAP_UQ_POWER = 4,            /* "power_W" */
  DEAP_UQ_MARGIN0 = 5,          /* "margin_rupture", then one per limit (deap_limit_id order) */
  DEAP_UQ_N_OUTPUTS = DEAP_UQ_MARGIN0 + DEAP_N_LIMITS
};

/* Name of an output (its JSON key); NULL if out of range. */
DEAP_API const char *deap_uq_output_name(int id);

/* Propagation options. Start from deap_uq_default_options(). */
typedef struct deap_uq_options {
  int n_samples;          /* Monte Carlo samples, default 1000; 0 = delta method only */
  unsigned long seed;     /* default 1; sample i draws from a generator seeded by (seed, i) */
  int threads;            /* 0 = one per online CPU (default); results identical for any count */
  double fd_step;         /* delta method: central-difference step in standard deviations of
                             each internal coordinate, default 0.1 */
  double nonlinear_tol;   /* flag an output when |sd_mc / sd_delta - 1| exceeds this or the MC
                             mean moves more than this many sd from the value; default 0.1 */
  double mc_reduce_tol;   /* Monte Carlo samples run quasi-static, corrected by the centre's
                             dynamic - quasi-static difference of each output, when the sd of
                             that difference over the distribution (delta method) is at most
                             this fraction of every output's sd (e.g. 0.05). Default 0 = never:
                             the linearised test cannot see a margin that sits on a kink (the
                             default scene is stretched exactly to the rupture limit), where the
                             corrected samples moved the rupture-crossing share 95 % -> 88 % */
  deap_sim_options sim;   /* options of every simulation (no trajectory callback or buffer) */
  deap_progress_fn progress; /* called from the calling thread; nonzero cancels (ECANCELED) */
  void *progress_data;
  long sample_max_steps;  /* ODE steps one sample (or difference) may take; past it the sample
                             counts as failed and over budget. Default 0 = 100 times the
                             centre's steps, at least DEAP_UQ_SAMPLE_MIN_STEPS; < 0 = no budget */
  double *samples;        /* NULL (default), or caller-owned n_samples x DEAP_UQ_N_OUTPUTS
                             doubles: sample i's outputs at samples[i * DEAP_UQ_N_OUTPUTS + id]
                             (NAN where it did not simulate), as the statistics saw them */
} deap_uq_options;

DEAP_API deap_uq_options deap_uq_default_options(void);

/* The smallest automatic per-sample budget (sample_max_steps 0), ODE steps. */
#define DEAP_UQ_SAMPLE_MIN_STEPS 20000L

/* A Monte Carlo interval resting on fewer than this share of the samples drawn (the others
 * failed, ran over their budget or gave no finite value) is not given: ci95_mc is NAN and
 * too_few_samples is set. */
#define DEAP_UQ_MIN_SAMPLE_SHARE 0.9

#define DEAP_UQ_TOP 3

/* One propagated output. NAN where a method did not run or every sample failed. */
typedef struct deap_uq_output {
  double value;                 /* at the centre parameters */
  double sd_delta;              /* delta method */
  double mean_mc, sd_mc;        /* Monte Carlo over the samples that simulated */
  double ci95_mc[2];            /* 2.5 and 97.5 percentiles of the samples */
  size_t n_valid;               /* samples with a finite value (0 when the Monte Carlo stopped
                                   early: see deap_uq_result_stopped_early) */
  int too_few_samples;          /* n_valid below DEAP_UQ_MIN_SAMPLE_SHARE of the samples drawn:
                                   no Monte Carlo mean, sd or interval (NAN) */
  int nonlinear;                /* delta and Monte Carlo disagree (see nonlinear_tol) */
  int n_top;                    /* dominant parameters, largest variance share first */
  int top_param[DEAP_UQ_TOP];   /* parameter index (deap_uq_param_name) */
  double top_share[DEAP_UQ_TOP];/* share of the delta variance (sums to 1 over all parameters) */
} deap_uq_output;

/* What the scene asks of the model compared with what the fit saw. */
typedef struct deap_uq_extrapolation {
  int extrapolated;             /* nonzero: the numbers are an extrapolation of the model */
  int scene_mode_tested;        /* the fit saw a test in the scene's mode (equibiaxial) */
  double scene_stretch_max;     /* largest stretch of the scene's cycle */
  double scene_I1_max;          /* first invariant there (equibiaxial) */
  double fitted_stretch_max;    /* largest stretch of any test the fit saw */
  double fitted_I1_max;         /* largest first invariant of any test the fit saw */
  char note[384];
} deap_uq_extrapolation;

/* The propagation of one distribution through one scene. Opaque (the pattern of deap_params):
 * create it with deap_uq_result_alloc, fill it with deap_uq_propagate, read it through the getters
 * below, free it with deap_uq_result_free. */
typedef struct deap_uq_result deap_uq_result;

/* A new zeroed result; NULL when out of memory. */
DEAP_API deap_uq_result *deap_uq_result_alloc(void);

/* Free a result; NULL is a no-op. */
DEAP_API void deap_uq_result_free(deap_uq_result *res);

/* ---- Getters. res must not be NULL. ---- */

/* Method of the parameter distribution, parameters propagated, Monte Carlo samples drawn and the
 * samples whose simulation failed (no equilibrium, error). */
DEAP_API deap_uq_method deap_uq_result_method(const deap_uq_result *res);
DEAP_API size_t deap_uq_result_n_params(const deap_uq_result *res);
DEAP_API int deap_uq_result_n_samples(const deap_uq_result *res);
DEAP_API int deap_uq_result_n_failed(const deap_uq_result *res);
/* Of the failed samples, those stopped by their step budget (sample_max_steps). */
DEAP_API int deap_uq_result_n_over_budget(const deap_uq_result *res);
/* Nonzero when the Monte Carlo stopped once more than 1 - DEAP_UQ_MIN_SAMPLE_SHARE of the samples
 * had failed: no interval, n_failed is that bound + 1, n_over_budget 0, the limit fractions NAN,
 * whatever the thread count. */
DEAP_API int deap_uq_result_stopped_early(const deap_uq_result *res);
/* Share of the samples that crossed a limit (deap_limit_id); NAN if out of range. */
DEAP_API double deap_uq_result_limit_fraction(const deap_uq_result *res, int limit);
/* One propagated output (deap_uq_output_id); NULL if out of range; valid as long as res. */
DEAP_API const deap_uq_output *deap_uq_result_output(const deap_uq_result *res, int id);
/* The scene's cycle r (from deap_simulate) against the tested range of the distribution's fit,
 * without a propagation: x (may be NULL) gets the check, and r keeps its note, so that the
 * cycle's text and JSON carry it ("extrapolation" in "cycle"). */
DEAP_API void deap_uq_check_range(const deap_param_dist *d, const deap_scene *scene,
                                  deap_sim_result *r, deap_uq_extrapolation *x);
/* What the scene asks of the model compared with the fit; valid as long as res. */
DEAP_API const deap_uq_extrapolation *deap_uq_result_extrapolation(const deap_uq_result *res);
/* The simulation at the centre parameters and deap_simulate's status there (0 or
 * DEAP_EUNSTABLE); valid as long as res. */
DEAP_API const deap_sim_result *deap_uq_result_centre(const deap_uq_result *res);
DEAP_API int deap_uq_result_centre_status(const deap_uq_result *res);
/* 1: the Monte Carlo samples ran quasi-static (mc_reduce_tol); the largest sd of the inertia
 * effect / sd_delta over the outputs (NAN = not tried). */
DEAP_API int deap_uq_result_mc_quasi_static(const deap_uq_result *res);
DEAP_API double deap_uq_result_mc_reduction_shift(const deap_uq_result *res);

/* Propagate dist through the scene: the centre simulation, the delta method (2 simulations per
 * parameter with a variance) and n_samples Monte Carlo samples drawn in the constrained
 * coordinates (C linear, stick-breaking logit of g, logit of log tau inside its window), in
 * parallel. Returns 0; DEAP_EINVAL for bad options; the centre simulation's status when it
 * fails (other than DEAP_EUNSTABLE); DEAP_ECANCELED; DEAP_ENOMEM. */
DEAP_API int deap_uq_propagate(const deap_param_dist *dist, const deap_scene *scene,
                      const deap_uq_options *opt, deap_uq_result *res, deap_error *err);

/* The propagation as a JSON object text: {"method", "parameters": {...}, "<output>": {"value",
 * "stderr", "ci95", "method", "delta": {...}, "monte_carlo": {...}, "nonlinear", "dominant"},
 * "limit_crossing_fraction", "extrapolation"}. Caller frees with free(); NULL on OOM. */
DEAP_API char *deap_uq_result_to_json(const deap_param_dist *dist, const deap_uq_result *res);

#ifdef __cplusplus
}
#endif
#endif
