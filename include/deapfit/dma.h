/* deapfit: DMA frequency sweeps at several temperatures: the reader, the master curve by
 * time-temperature superposition (free shifts, then WLF and Arrhenius fitted to them) and the
 * Prony series of the master curve (model.md section 2 at small strain). */
#ifndef DEAPFIT_DMA_H
#define DEAPFIT_DMA_H

#include "deapfit/export.h"
#include "deapfit/error.h"
#include <stddef.h>

#ifdef __cplusplus
extern "C" {
#endif

/* Most temperatures (sets) a sweep file may hold, and most Prony terms of its series. */
#define DEAP_DMA_MAX_TEMPS 64
#define DEAP_DMA_MAX_TERMS 24

/* Gas constant (J/(mol K), CODATA 2018 exact) and 0 degC in K, for the Arrhenius shift. */
#define DEAP_GAS_CONSTANT   8.314462618
#define DEAP_ZERO_CELSIUS_K 273.15

/* One DMA file in SI units: rows grouped by temperature (a set column, else runs of rows whose
 * temperature stays within 1 K of the run's first), groups in file order. */
typedef struct deap_dma_sweep {
  char *path;            /* as given to deap_dma_read */
  char sha256[65];       /* hex digest of the file's bytes */
  int shear;             /* 1: the moduli are G', G'' (shear), 0: E', E'' (tensile) */
  size_t n;              /* data rows */
  double *frequency_hz;  /* Hz, > 0 (an angular-frequency column is divided by 2 pi) */
  double *storage_pa;    /* E' or G', Pa, > 0 */
  double *loss_pa;       /* E'' or G'', Pa, > 0 (from tan delta times the storage modulus, or
                            the storage modulus from the loss modulus over tan delta) */
  double *temperature_c; /* degC */
  long *line;            /* physical line (1-based) of each row */
  size_t n_groups;       /* temperatures */
  size_t group_start[DEAP_DMA_MAX_TEMPS + 1];     /* rows of group g: [start[g], start[g + 1]) */
  double group_temperature_c[DEAP_DMA_MAX_TEMPS]; /* degC, mean over the group's rows */
  char notes[512]; /* what the reader did ("units row used", "frequency in Hz assumed") */
} deap_dma_sweep;

/* Read a DMA sweep file: a header naming frequency (f, freq, frequency [Hz|kHz|rad/s]), storage
 * (E_stor, E', storage modulus, G_stor, G'), loss (E_loss, E'', loss modulus, G'') or tan delta
 * (tan delta, tan_del, tand), temperature (T, temp, temperature [C|K]) and optionally a set
 * (set, id) column; units in brackets or in a units row under the header ("Hz, MPa, MPa, C, -");
 * a UTF-8 BOM, CRLF, quotes, '#' comments, ',' ';' or tab delimiters as in deap_record_read.
 * Moduli need a pressure unit. On failure returns DEAP_EIO, DEAP_EPARSE, DEAP_EUNITS or
 * DEAP_EDATA with err naming file, line, column; *out NULL. Free with deap_dma_sweep_free. */
DEAP_API int deap_dma_read(const char *path, deap_dma_sweep **out, deap_error *err);

/* Free a sweep; NULL is a no-op. */
DEAP_API void deap_dma_sweep_free(deap_dma_sweep *sweep);

/* Storage and loss modulus of a Prony series at angular frequency omega (rad/s) in the same
 * units as e_inf and e[k]: E'(w) = E_inf + sum E_k w^2 tau_k^2 / (1 + w^2 tau_k^2),
 * E''(w) = sum E_k w tau_k / (1 + w^2 tau_k^2) (tau_k in s). */
DEAP_API void deap_prony_moduli(double e_inf, size_t n_terms, const double *e, const double *tau,
                                double omega, double *storage, double *loss);

/* Options of deap_dma_fit. Start from deap_dma_default_options(). */
typedef struct deap_dma_options {
  double reference_c; /* degC: reference temperature, must be one of the sweep's temperatures
                         (within 1 K); NAN (default) = the middle one (index (n - 1) / 2) */
  int prony_terms;   /* 1..DEAP_DMA_MAX_TERMS, or 0 (default) = chosen by AICc among 1..max_terms */
  int max_terms;     /* default 16 */
  int refine_shifts; /* 0 (default): the shifts of the overlap construction, their covariance
                         propagated into the series'; nonzero: refined jointly with the series
                         (the construction is the start and stays in overlap_log10_aT) */
} deap_dma_options;

DEAP_API deap_dma_options deap_dma_default_options(void);

/* What deap_dma_fit found. Intervals are 95 % (1.96 standard errors). */
typedef struct deap_dma_result {
  int shear;              /* the moduli were G', G'' */
  double reference_c;     /* degC */
  size_t reference_index; /* its group */
  size_t n_temps;         /* groups, sorted by temperature */
  double temperature_c[DEAP_DMA_MAX_TEMPS];
  size_t n_points[DEAP_DMA_MAX_TEMPS];
  double overlap_log10_aT[DEAP_DMA_MAX_TEMPS];    /* the overlap construction (pairwise) */
  double overlap_log10_aT_se[DEAP_DMA_MAX_TEMPS]; /* its standard error (the pairwise errors
                                                     added in quadrature from the reference) */
  double log10_aT[DEAP_DMA_MAX_TEMPS];    /* the shifts the Prony series uses (refined, or the
                                             overlap ones); 0 at the reference */
  double log10_aT_se[DEAP_DMA_MAX_TEMPS]; /* their standard error (0 at the reference) */
  /* WLF: log10 aT = -C1 (T - Tref) / (C2 + T - Tref), generalised least squares on the shifts
   * with their covariance; standard errors scaled by sqrt(chi2/dof) when that exceeds 1. */
  double wlf_C1, wlf_C1_se; /* - */
  double wlf_C2, wlf_C2_se; /* K */
  double wlf_rms;           /* decades: RMS of log10 aT - WLF over the temperatures */
  double wlf_chi2_dof;
  /* Arrhenius: log10 aT = Ea / (R ln 10) (1/T - 1/Tref), T in K. */
  double arrhenius_Ea, arrhenius_Ea_se; /* J/mol */
  double arrhenius_rms;                 /* decades */
  double arrhenius_chi2_dof;
  /* Prony series at Tref: E'(w) = E_inf + sum E_k ... (deap_prony_moduli), E_0 = E_inf + sum E_k. */
  int n_terms;
  double e_inf, e_inf_se;                                 /* Pa */
  double e0;                                              /* Pa, instantaneous (glassy) modulus */
  double e[DEAP_DMA_MAX_TERMS], e_se[DEAP_DMA_MAX_TERMS]; /* Pa */
  double g[DEAP_DMA_MAX_TERMS], g_se[DEAP_DMA_MAX_TERMS]; /* -, g_k = E_k / E_0 */
  double tau[DEAP_DMA_MAX_TERMS], tau_se[DEAP_DMA_MAX_TERMS]; /* s, at Tref */
  int outside[DEAP_DMA_MAX_TERMS];         /* 1/tau_k outside the master curve's omega window */
  double omega_min, omega_max;             /* rad/s at Tref: the master curve's reduced window */
  double storage_rms_pct, storage_max_pct; /* |model/data - 1| of E' over the master curve, % */
  double loss_rms_pct, loss_max_pct;       /* the same for E'' */
  double aicc;
  char selection[512]; /* each term count's AICc when chosen automatically */
  char warnings[1024]; /* '; '-separated, may be empty */
} deap_dma_result;

/* The master curve of a sweep and its Prony series (see deap_dma_result). Needs at least two
 * temperatures for the shifts (one: no shifts, the Prony series only), 4 points per temperature
 * and an overlap of neighbouring curves. Returns 0, DEAP_EINVAL for bad options, DEAP_EDATA
 * when neighbouring curves do not overlap, DEAP_ENOCONV / DEAP_ESOLVER from the solves. */
DEAP_API int deap_dma_fit(const deap_dma_sweep *sweep, const deap_dma_options *opt,
                          deap_dma_result *out, deap_error *err);

/* The WLF and Arrhenius log10 aT at temperature_c (degC) of a result. */
DEAP_API double deap_dma_wlf(const deap_dma_result *r, double temperature_c);
DEAP_API double deap_dma_arrhenius(const deap_dma_result *r, double temperature_c);

#ifdef __cplusplus
}
#endif
#endif
