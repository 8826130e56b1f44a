/* Private: the rows of a purely hyperelastic fit folded as they arrive (fit_fold.c). A fold is
 * the QR factor of the unweighted [Yeoh basis | stress] of its rows plus their stress moments;
 * a shape is what the fit's checks need of a record's stretch history (loading range, a hold at
 * the peak). Both take one row at a time, so the same code serves a record's arrays
 * (fit_problem.c) and a file streamed without keeping its rows (fit_stream.c). */
#ifndef DEAP_FIT_FOLD_H
#define DEAP_FIT_FOLD_H

#include "deapfit/model.h"
#include "deapfit/record.h"
#include "rowqr.h"

#include <stddef.h>

typedef struct deap__fold {
  deap_rowqr qr;              /* unweighted factor of [basis | y]; qr.buf[DEAP_YEOH_N] holds the
                                 stress of the qr.fill rows waiting to be folded */
  double l[DEAP_ROWQR_CHUNK]; /* their stretch */
  deap_mode mode;
  double n, mean, m2;         /* stress of the rows folded: count, mean (Pa), M2 (Pa^2) */
  double lo, hi;              /* and its extremes (Pa) */
} deap__fold;

/* An empty fold for rows of deformation mode `mode`. */
void deap__fold_init(deap__fold *f, deap_mode mode);

/* Fold the waiting rows (their basis, stress moments, QR update) in one chunk. */
void deap__fold_flush(deap__fold *f);

/* Append one row (stretch, stress in Pa); a full chunk is folded. */
static inline void deap__fold_push(deap__fold *f, double stretch, double stress) {
  f->l[f->qr.fill] = stretch;
  f->qr.buf[DEAP_YEOH_N][f->qr.fill] = stress;
  if (++f->qr.fill == DEAP_ROWQR_CHUNK) deap__fold_flush(f);
}

/* Rows folded or waiting. */
static inline size_t deap__fold_rows(const deap__fold *f) { return f->qr.rows + f->qr.fill; }

/* Append src's rows after dst's and empty src. While src's rows all still wait (fewer than a
 * chunk) they are pushed one by one, the arithmetic of pushing them to dst in the first place;
 * otherwise the two factors and moments are merged (equal up to rounding). */
void deap__fold_append(deap__fold *dst, deap__fold *src);

/* Extremes, mean and sum of squared deviations of m stress values (Pa, Pa, Pa, Pa^2). */
void deap__chunk_moments(const double *y, size_t m, double *ymin, double *ymax, double *mean,
                         double *m2);

/* A stretch history seen row by row: its peak (first maximum), the lowest stretch up to it, how
 * long the stretch stays within 1% of that range of the peak after it, the time span. */
typedef struct deap__shape {
  size_t n;                   /* rows seen */
  size_t peak_index;
  double peak, lo_all, lo_loading;
  double t0, t_end, t_peak, t_hold_end; /* s; NAN without a time column */
  int holding;                /* the rows since the peak are all within the hold band */
} deap__shape;

void deap__shape_init(deap__shape *s);
/* One row (t NAN without a time column); returns 1 if it is a new peak. */
int deap__shape_row(deap__shape *s, double t, double stretch);
/* The shape of a record's stretch history (zeroed shape without a stretch column). */
void deap__shape_of_record(const deap_record *rec, deap__shape *s);
/* Stretch range of the loading branch (rows 0 to the peak). */
static inline double deap__shape_loading_range(const deap__shape *s) { return s->peak - s->lo_loading; }

/* A file's rows as a purely hyperelastic fit uses them (its branch) and its shape. */
typedef struct deap__folded {
  deap__fold fold;
  deap__shape shape;
} deap__folded;

#endif
