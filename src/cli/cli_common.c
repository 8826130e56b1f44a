#include "cli.h"

#include <ctype.h>
#include <errno.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

/* The library names its own options ("option area_m2"); the command line adds its flag. */
static const struct {
  const char *option, *flag;
} option_flags[] = {
    {"gauge_length_m", "--gauge-length MM"}, {"area_m2", "--area MM2"},
    {"allow_compression", "--allow-compression"}, {"allow_nonrelaxing", "--allow-nonrelaxing"},
    {"prony_terms", "--prony-terms N|auto"}, {"overwrite", "--force"},
    {"stretch_max", "--stretch-max"}, {"rate", "--rate"}, {"ramp_time", "--ramp-time"},
    {"hold_time", "--hold-time"}, {"n_cycles", "--cycles"}, {"n_points", "--points"},
    {"noise_rel", "--noise-rel"},
};

/* Append " (command line: FLAG, ...)" for each "option NAME" in msg, once per flag. */
static void append_flags(const char *msg, char *out, size_t n) {
  const char *sep = " (command line: ";
  for (size_t i = 0; i < sizeof option_flags / sizeof option_flags[0]; i++) {
    const size_t len = strlen(option_flags[i].option);
    for (const char *s = strstr(msg, "option "); s; s = strstr(s + 1, "option ")) {
      const char *name = s + strlen("option ");
      if (strncmp(name, option_flags[i].option, len) || isalnum((unsigned char)name[len]) ||
          name[len] == '_')
        continue;
      const size_t used = strlen(out);
      snprintf(out + used, n - used, "%s%s", sep, option_flags[i].flag);
      sep = ", ";
      break;
    }
  }
  if (*sep == ',') {
    const size_t used = strlen(out);
    snprintf(out + used, n - used, ")");
  }
}

void cli_print_error(const deap_error *err) {
  char buf[2048], flags[256] = "";
  append_flags(err->message, flags, sizeof flags);
  fprintf(stderr, "deapfit: %s%s\n", deap_error_format(err, buf, sizeof buf), flags);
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
