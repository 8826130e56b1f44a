/* Status codes: their names (deap_strerror) and the detailed error record (deapfit/error.h). */
#include "internal.h"

#include <gsl/gsl_errno.h>
#include <stdarg.h>
#include <stdio.h>
#include <string.h>
#include <threads.h>

const char *deap_strerror(int code) {
  switch (code) {
  case DEAP_OK: return "success";
  case DEAP_ENOMEM: return "out of memory";
  case DEAP_EIO: return "input/output error";
  case DEAP_EPARSE: return "malformed input";
  case DEAP_EUNITS: return "unknown or inconsistent unit";
  case DEAP_EDATA: return "unusable data";
  case DEAP_EINVAL: return "invalid argument";
  case DEAP_EEXIST: return "output file exists";
  case DEAP_ENOCONV: return "solver did not converge";
  case DEAP_ESOLVER: return "solver failure";
  case DEAP_ESCENE: return "invalid scene";
  case DEAP_EUNSTABLE: return "physical instability or limit crossed";
  case DEAP_ECANCELED: return "cancelled by the caller";
  case DEAP_ESTOPPED: return "simulation stopped by the caller";
  case DEAP_ENOFIT: return "the fit explains nothing";
  default: return "unknown error";
  }
}

void deap_error_clear(deap_error *err) {
  if (!err) return;
  memset(err, 0, sizeof *err);
}

void deap__strlcpy(char *dst, const char *src, size_t n) {
  if (!dst || n == 0) return;
  if (!src) src = "";
  size_t len = strlen(src);
  if (len >= n) len = n - 1;
  memcpy(dst, src, len);
  dst[len] = '\0';
}

int deap__fail(deap_error *err, int code, const char *file, long line, long column,
              const char *column_name, const char *fmt, ...) {
  if (!err) return code;
  err->code = code;
  deap__strlcpy(err->file, file, sizeof err->file);
  err->line = line;
  err->column = column;
  deap__strlcpy(err->column_name, column_name, sizeof err->column_name);
  va_list ap;
  va_start(ap, fmt);
  vsnprintf(err->message, sizeof err->message, fmt, ap);
  va_end(ap);
  return code;
}

char *deap_error_format(const deap_error *err, char *buf, unsigned long n) {
  if (!buf || n == 0) return buf;
  if (!err) { deap__strlcpy(buf, "", n); return buf; }
  size_t used = 0;
  int w = 0;
  if (err->file[0]) {
    w = snprintf(buf, n, "%s", err->file);
    if (err->line > 0) w += snprintf(buf + w, n > (size_t)w ? n - w : 0, ":%ld", err->line);
    if (err->column > 0) w += snprintf(buf + w, n > (size_t)w ? n - w : 0, ":%ld", err->column);
    if (err->column_name[0])
      w += snprintf(buf + w, n > (size_t)w ? n - w : 0, " (column '%s')", err->column_name);
    w += snprintf(buf + w, n > (size_t)w ? n - w : 0, ": ");
  }
  used = (size_t)w < n ? (size_t)w : n - 1;
  snprintf(buf + used, n - used, "%s", err->message[0] ? err->message : deap_strerror(err->code));
  return buf;
}

/* GSL's error handler is process-wide: switched off once (call_once, so that fits running on
 * several threads do not race on it). */
static once_flag gsl_quiet_once = ONCE_FLAG_INIT;
static void gsl_quiet_now(void) { gsl_set_error_handler_off(); }
void deap__gsl_quiet(void) { call_once(&gsl_quiet_once, gsl_quiet_now); }
