#include "cli.h"

#include <errno.h>
#include <math.h>
#include <stdlib.h>

void cli_print_error(const deap_error *err) {
  char buf[2048];
  fprintf(stderr, "deapfit: %s\n", deap_error_format(err, buf, sizeof buf));
}

int cli_parse_double(const char *opt, const char *text, double *out) {
  char *end;
  errno = 0;
  double v = text ? strtod(text, &end) : 0;
  if (!text || end == text || *end || errno || !isfinite(v)) {
    fprintf(stderr, "deapfit: %s expects a number, got '%s'\n", opt, text ? text : "");
    return -1;
  }
  *out = v;
  return 0;
}

int cli_parse_size(const char *opt, const char *text, size_t *out) {
  char *end;
  errno = 0;
  long long v = text ? strtoll(text, &end, 10) : -1;
  if (!text || end == text || *end || errno || v < 0) {
    fprintf(stderr, "deapfit: %s expects a whole number >= 0, got '%s'\n", opt, text ? text : "");
    return -1;
  }
  *out = (size_t)v;
  return 0;
}

int cli_exit_for(int status, int step_code) {
  if (status == DEAP_EEXIST || status == DEAP_EIO) return CLI_EOUTPUT;
  return step_code;
}

int cli_parse_positive(const char *opt, const char *text, const char *unit, double *out) {
  if (cli_parse_double(opt, text, out)) return -1;
  if (!(*out > 0)) {
    fprintf(stderr, "deapfit: %s expects a value > 0 %s, got '%s'\n", opt, unit, text);
    return -1;
  }
  return 0;
}

int cli_parse_count(const char *opt, const char *text, size_t min, size_t *out) {
  if (cli_parse_size(opt, text, out)) return -1;
  if (*out < min) {
    fprintf(stderr, "deapfit: %s expects a whole number >= %zu, got '%s'\n", opt, min, text);
    return -1;
  }
  return 0;
}
