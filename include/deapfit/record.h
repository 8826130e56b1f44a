/* deapfit: reading one tensile or relaxation test file (CSV) into a test record in SI units. */
#ifndef DEAPFIT_RECORD_H
#define DEAPFIT_RECORD_H

#include "deapfit/export.h"
#include "deapfit/error.h"
#include "deapfit/model.h"
#include <stddef.h>

#ifdef __cplusplus
extern "C" {
#endif

/* What the file is expected to contain; decides the checks applied. */
typedef enum deap_test_kind {
  DEAP_TEST_TENSILE = 0,   /* stretch (or strain or displacement) and stress (or force) */
  DEAP_TEST_RELAXATION = 1, /* time and stress (or force); stretch optional */
  DEAP_TEST_TRACE = 2       /* a bench trace (deap_measure): time, voltage and current (or shunt
                               voltage with shunt_ohm); the record's stretch array holds the
                               voltage (V) and its stress array the current (A) */
} deap_test_kind;

/* Options of deap_record_read. Start from deap_read_default_options(). */
typedef struct deap_read_options {
  deap_test_kind kind;
  deap_mode mode;            /* deformation mode of the test (uniaxial default) */
  double gauge_length_m;     /* m, > 0 to convert displacement to stretch; 0 = not given */
  double area_m2;            /* m^2, > 0 to convert force to nominal stress; 0 = not given */
  const char *columns;       /* NULL, or an override "role[unit],role[unit],..." one per column,
                                roles time|stretch|strain|displacement|stress|force|skip, e.g.
                                "time[s],displacement[mm],force[N]" */
  int allow_compression;     /* nonzero: accept stretch < 1 - 1e-3 (checked in tensile and
                                relaxation tests alike) */
  int allow_nonrelaxing;     /* nonzero: fit relaxation data whose stress does not decrease */
  size_t max_rows;           /* refuse a file with more data rows than this (DEAP_EDATA, as
                                soon as the row after the cap is read); 0 = no cap */
  double shunt_ohm;          /* ohm, > 0: a trace's shunt-voltage column gives the current
                                I = V_shunt / shunt_ohm; 0 = not given */
} deap_read_options;

/* Default max_rows: 5e7 rows, 1.6 GB of arrays (32 bytes per row kept), about 2.8 GB of
 * CSV at the 56 bytes per row of `deapfit synth`. */
#define DEAP_READ_MAX_ROWS ((size_t)50000000)

/* Defaults: tensile, uniaxial, no geometry, no override, strict checks, max_rows
 * DEAP_READ_MAX_ROWS. */
DEAP_API deap_read_options deap_read_default_options(void);

/* One test in SI units. Arrays have n entries; an absent column is NULL. */
typedef struct deap_record {
  char *path;            /* as given to deap_record_read */
  char sha256[65];       /* hex digest of the file's bytes */
  deap_test_kind kind;
  deap_mode mode;
  size_t n;              /* data rows kept */
  double *time;          /* s, strictly increasing, or NULL */
  double *stretch;       /* -, > 0, or NULL (relaxation file without a stretch column) */
  double *stress;        /* nominal stress, Pa */
  long *line;            /* physical line number (1-based) of each row in the file */
  double peak_stretch;   /* max of stretch (NAN if no stretch column) */
  size_t peak_index;     /* row of peak stretch (end of the loading branch); without a stretch
                            column, the row of peak stress (end of a relaxation ramp) */
  char notes[512];       /* things the reader did that a user should know (e.g. units row used,
                            encoding guessed, rows dropped), '; '-separated, may be empty */
} deap_record;

/* Read a test file. On success *out owns a new record (free with deap_record_free).
 * On failure returns a status, *out is NULL and err names file, line, column and what was
 * expected. Handles UTF-8 (with or without BOM) and GBK header text, CRLF, quoted numbers,
 * ',' ';' or tab delimiters, decimal commas with ';' delimiters, blank and '#' comment lines,
 * a units row below the header. Streams the file: memory is a 2 MiB buffer plus the rows
 * kept; a line longer than 1 MiB or more rows than opt->max_rows is refused when reached. */
DEAP_API int deap_record_read(const char *path, const deap_read_options *opt, deap_record **out,
                              deap_error *err);

/* Read a file that may hold several curves: one record per value of an `id` column (header
 * name id, curve or curve_id), in order of first appearance, and, in a file without a time
 * column, time built from a `rate` column (stretch rate in 1/s, header name rate or
 * stretch_rate: t advances by |d stretch| / rate, loading and unloading alike), as published
 * digitised curves come (`id,stretch,stress,rate`). A file with neither column gives the one
 * record deap_record_read gives. Each curve gets the checks of deap_record_read (row count,
 * stretch, the relaxation shape for opt->kind relaxation); errors name file:line:column. A
 * curve's path is "FILE#id=ID" and its sha256 that of the file's hex digest followed by
 * "#id=ID" (distinct per curve, stable across reads); its notes say which curve it is and
 * where its time came from. A curve with two rates, an empty id or a rate <= 0 is refused;
 * several curves with a time column are not supported (DEAP_EPARSE). On success *out holds
 * *n new records (free with deap_record_set_free); on failure *out is NULL and *n 0. */
DEAP_API int deap_record_read_set(const char *path, const deap_read_options *opt,
                                  deap_record ***out, size_t *n, deap_error *err);

/* Free the records of deap_record_read_set and the array; NULL is a no-op. */
DEAP_API void deap_record_set_free(deap_record **recs, size_t n);

/* One data row as deap_record_stream delivers it, in SI units. */
typedef struct deap_row {
  size_t index;   /* 0-based data row */
  long line;      /* physical line number (1-based) */
  double time;    /* s, or NAN without a time column */
  double stretch; /* - */
  double stress;  /* nominal stress, Pa */
} deap_row;

/* Called once per data row, in file order, after the row passed the per-row checks. Return 0
 * to go on; nonzero stops the read (deap_record_stream returns DEAP_ECANCELED). */
typedef int (*deap_row_fn)(const deap_row *row, void *user);

/* What deap_record_stream learnt of the whole file: a deap_record without the arrays. */
typedef struct deap_stream_summary {
  char sha256[65];     /* hex digest of the file's bytes */
  size_t n;            /* data rows delivered */
  double peak_stretch; /* max of stretch */
  size_t peak_index;   /* row of peak stretch (end of the loading branch) */
  long peak_line;      /* its line */
  int has_time;        /* the file has a time column */
  char notes[512];     /* as deap_record.notes */
} deap_stream_summary;

/* Read a tensile test file row by row without keeping the rows: memory is the 2 MiB read buffer
 * whatever the row count. Each row gets the checks of deap_record_read that need only the rows
 * before it (finite values, time strictly increasing, stretch > 0, compression) before it is
 * delivered; the checks that need the whole file (the row count, strain written as percent
 * without its unit) run at the end. So on any nonzero return the caller discards what the rows
 * built. Relaxation tests need the whole record for their hold checks: kind must be tensile
 * (DEAP_EINVAL otherwise). summary may be NULL. */
DEAP_API int deap_record_stream(const char *path, const deap_read_options *opt, deap_row_fn fn,
                                void *user, deap_stream_summary *summary, deap_error *err);

/* Build a record from arrays already in SI units (copies them; time or stretch may be NULL).
 * path is a label for messages. Applies the same checks as deap_record_read. */
DEAP_API int deap_record_from_arrays(const char *path, deap_test_kind kind, deap_mode mode,
                                     size_t n, const double *time, const double *stretch,
                                     const double *stress, deap_record **out, deap_error *err);

/* Free a record; NULL is a no-op. */
DEAP_API void deap_record_free(deap_record *rec);

/* SHA-256 of a file's bytes as 64 lowercase hex digits plus NUL. Returns 0 or DEAP_EIO. */
DEAP_API int deap_sha256_file(const char *path, char hex[65], deap_error *err);

#ifdef __cplusplus
}
#endif
#endif
