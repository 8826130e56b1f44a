/* `--plot DIR` (cli_plot.h): the table of fitted parameters in index.html, each with its value,
 * its 95 % intervals (the fit's noise-only one and, when the figures use it, the block
 * bootstrap's) and its flags (not identifiable, on a bound). */
#define _POSIX_C_SOURCE 200809L
#include "cli_plot_internal.h"

#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* The unit of a fitted parameter and its scale from SI (C, sigma0: kPa; g: -; tau: s). */
static const char *unit_of(const char *name, double *scale) {
  *scale = 1;
  if (name[0] == 'C' || !strncmp(name, "sigma0", 6)) return *scale = 1e-3, "kPa";
  if (!strncmp(name, "tau", 3)) return "s";
  return "-";
}

/* The material-parameter index (deap_material_n_params order) of a fitted parameter; -1 for
 * one that is not a material parameter (a step stress sigma0_<file#>). */
static int material_index(const char *name) {
  int k;
  if (!strcmp(name, "C10")) return 0;
  if (!strcmp(name, "C20")) return 1;
  if (!strcmp(name, "C30")) return 2;
  if (sscanf(name, "g_%d", &k) == 1 && k >= 1) return DEAP_YEOH_N + 2 * (k - 1);
  if (sscanf(name, "tau_%d", &k) == 1 && k >= 1) return DEAP_YEOH_N + 2 * (k - 1) + 1;
  return -1;
}

static void cat(char **s, size_t *len, size_t *cap, const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 4, 5)))
#endif
    ;

static void cat(char **s, size_t *len, size_t *cap, const char *fmt, ...) {
  va_list ap;
  va_start(ap, fmt);
  const int n = vsnprintf(NULL, 0, fmt, ap);
  va_end(ap);
  if (n < 0 || !*s) return;
  if (*len + (size_t)n + 1 > *cap) {
    const size_t c = 2 * (*len + (size_t)n + 1);
    char *t = realloc(*s, c);
    if (!t) {
      free(*s);
      *s = NULL;
      return;
    }
    *s = t, *cap = c;
  }
  va_start(ap, fmt);
  vsnprintf(*s + *len, (size_t)n + 1, fmt, ap);
  va_end(ap);
  *len += (size_t)n;
}

void cli_plot_params(cli_plot *pl, const deap_params *p, const deap_param_dist *dist) {
  if (!pl || !p || p->n_fit_params == 0) return;
  size_t len = 0, cap = 4096;
  char *s = malloc(cap);
  if (s) s[0] = '\0';
  const int boot = dist && dist->method == DEAP_UQ_BLOCK_BOOTSTRAP;
  cat(&s, &len, &cap,
      "<h2>Fitted parameters</h2>\n<table border=\"1\" cellpadding=\"4\" "
      "style=\"border-collapse:collapse\" id=\"parameters\">\n<tr><th>parameter</th><th>value</th>"
      "<th>unit</th><th>95 %% interval (fit, iid residuals)</th>%s<th>flags</th></tr>\n",
      boot ? "<th>95 % interval (block bootstrap: value &plusmn; 1.96 sd)</th>" : "");
  for (size_t i = 0; i < p->n_fit_params; i++) {
    double sc;
    const char *unit = unit_of(p->names[i], &sc);
    char flags[96] = "";
    if (!p->identifiable[i]) snprintf(flags, sizeof flags, "NOT IDENTIFIABLE");
    if (p->at_bound[i])
      snprintf(flags + strlen(flags), sizeof flags - strlen(flags), "%sAT BOUND",
               flags[0] ? ", " : "");
    cat(&s, &len, &cap, "<tr%s><td>%s</td><td>%.5g</td><td>%s</td>",
        flags[0] ? " style=\"background:#fde0d0\"" : "", p->names[i], p->value[i] * sc, unit);
    if (isfinite(p->ci95_low[i]) && isfinite(p->ci95_high[i]))
      cat(&s, &len, &cap, "<td>[%.5g, %.5g]</td>", p->ci95_low[i] * sc, p->ci95_high[i] * sc);
    else cat(&s, &len, &cap, "<td>not estimated</td>");
    if (boot) {
      const int k = material_index(p->names[i]);
      const double v = k >= 0 && (size_t)k < dist->n ? dist->covariance[k * DEAP_UQ_MAX_P + k] : NAN;
      if (v > 0) {
        const double h = 1.96 * sqrt(v);
        cat(&s, &len, &cap, "<td>[%.5g, %.5g]</td>", (p->value[i] - h) * sc, (p->value[i] + h) * sc);
      } else cat(&s, &len, &cap, "<td>%s</td>", k < 0 ? "not a material parameter" : "held fixed");
    }
    cat(&s, &len, &cap, "<td>%s</td></tr>\n", flags[0] ? flags : "");
  }
  cat(&s, &len, &cap, "</table>\n<p>NOT IDENTIFIABLE: the data do not determine the number "
                      "(do not trust it); AT BOUND: the value is the bound of its search "
                      "window, not a fitted optimum.</p>\n");
  if (s) cli_plot_html(pl, s);
  free(s);
}
