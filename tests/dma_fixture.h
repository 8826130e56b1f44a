/* Synthetic DMA sweeps for the tests: a thermorheologically simple Prony material with a WLF
 * shift, sampled at 10 frequencies from 0.1 to 100 Hz per temperature with seeded log-normal
 * noise on E' and E'', written as a CSV the reader takes. */
#ifndef DEAP_DMA_FIXTURE_H
#define DEAP_DMA_FIXTURE_H

#include "deapfit/dma.h"
#include <math.h>
#include <stdint.h>
#include <stdio.h>

#ifndef M_PI
#define M_PI 3.14159265358979323846
#endif

#define DF_TERMS 4
#define DF_TEMPS 8

/* The truth at Tref = 30 C (the middle of 0..70 C, index (8 - 1) / 2 = 3), E in Pa, tau in s. */
static const double df_tref = 30, df_c1 = 8.86, df_c2 = 101.6; /* WLF, C2 in K */
static const double df_e_inf = 1e6;
static const double df_e[DF_TERMS] = {30e6, 20e6, 10e6, 5e6};
static const double df_tau[DF_TERMS] = {1e-5, 1e-3, 1e-1, 10};

static inline double df_temperature(int t) { return 10.0 * t; } /* 0, 10, ..., 70 C */

static inline double df_log10_aT(double temperature_c) {
  const double d = temperature_c - df_tref;
  return -df_c1 * d / (df_c2 + d);
}

/* xorshift64* and Box-Muller: a seeded standard normal. */
static inline double df_normal(uint64_t *s) {
  double u[2];
  for (int k = 0; k < 2; ++k) {
    *s ^= *s >> 12, *s ^= *s << 25, *s ^= *s >> 27;
    u[k] = ((double)((*s * 2685821657736338717ULL) >> 11) + 0.5) / 9007199254740992.0;
  }
  return sqrt(-2 * log(u[0])) * cos(2 * M_PI * u[1]);
}

/* Write the sweep with relative noise sigma (log-normal) to path; returns 0 or -1. */
static inline int df_write(const char *path, uint64_t seed, double sigma) {
  FILE *f = fopen(path, "w");
  if (!f) return -1;
  uint64_t s = seed * 0x9E3779B97F4A7C15ULL + 1;
  fprintf(f, "f,E_stor,E_loss,T,Set\nHz,MPa,MPa,C,-\n");
  for (int t = 0; t < DF_TEMPS; ++t)
    for (int i = 0; i < 10; ++i) {
      const double hz = pow(10.0, -1 + i / 3.0), T = df_temperature(t);
      double es, el;
      deap_prony_moduli(df_e_inf, DF_TERMS, df_e, df_tau, 2 * M_PI * hz * pow(10.0, df_log10_aT(T)),
                        &es, &el);
      es *= exp(sigma * df_normal(&s)), el *= exp(sigma * df_normal(&s));
      fprintf(f, "%.17g,%.17g,%.17g,%.17g,%d\n", hz, es / 1e6, el / 1e6, T, t);
    }
  return fclose(f) ? -1 : 0;
}

#endif
