/* deapfit: status codes and the detailed error record every fallible call fills. */
#ifndef DEAPFIT_ERROR_H
#define DEAPFIT_ERROR_H

#include "deapfit/export.h"
#ifdef __cplusplus
extern "C" {
#endif

/* Status codes: 0 is success, every failure a named positive code. */
enum deap_status {
  DEAP_OK = 0,
  DEAP_ENOMEM = 1,    /* out of memory */
  DEAP_EIO = 2,       /* a file could not be opened, read or written */
  DEAP_EPARSE = 3,    /* malformed input text (CSV, JSON) */
  DEAP_EUNITS = 4,    /* unknown or inconsistent unit */
  DEAP_EDATA = 5,     /* well-formed input that is physically or numerically unusable */
  DEAP_EINVAL = 6,    /* invalid argument or option */
  DEAP_EEXIST = 7,    /* output file exists and overwriting was not allowed */
  DEAP_ENOCONV = 8,   /* an iterative solver did not converge */
  DEAP_ESOLVER = 9,   /* a solver backend failed (exception, singular system, NaN) */
  DEAP_ESCENE = 10,   /* invalid scene description */
  DEAP_EUNSTABLE = 11, /* a physical instability or limit made the requested result undefined */
  DEAP_ECANCELED = 12,  /* the caller's progress callback asked to stop a fit */
  DEAP_ESTOPPED = 13,   /* the caller's trajectory callback stopped a simulation */
  DEAP_ENOFIT = 14      /* a fit that explains nothing (R^2 <= 0, constant stress, no stretch range) */
};

/* Short constant text for a status code; never NULL. */
DEAP_API const char *deap_strerror(int code);

/* Detailed error owned by the caller. Where a field does not apply: line and column are 0,
 * file and column_name are empty strings. */
typedef struct deap_error {
  int code;              /* one of enum deap_status */
  char file[512];        /* input file the error refers to */
  long line;             /* 1-based physical line in that file */
  long column;           /* 1-based field (column) number */
  char column_name[64];  /* header name of that column, when known */
  char message[768];     /* what was found and what was expected */
} deap_error;

/* Reset an error record to "no error". Accepts NULL. */
DEAP_API void deap_error_clear(deap_error *err);

/* Format "file:line:column (name): message" into buf (size n); returns buf. */
DEAP_API char *deap_error_format(const deap_error *err, char *buf, unsigned long n);

#ifdef __cplusplus
}
#endif
#endif
