/* Uncertainty in the CLI: progress on a terminal, the printed intervals, the JSON splice. */
#define _POSIX_C_SOURCE 200809L /* clock_gettime, fileno */
#include "cli_uq.h"
#include "cli.h"
#include "uq_result_internal.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <unistd.h>

int cli_uq_bootstrap(const deap_params *p, const deap_record *const *records, size_t n_records,
                     deap_param_dist *dist) {
  if (!isfinite(p->material.C10)) return DEAP_EINVAL;
  deap_error err;
  deap_error_clear(&err);
  cli_progress("block bootstrap of the parameters", 0.0, NULL);
  const int rc = deap_uq_block_bootstrap(p, records, n_records, NULL, dist, &err);
  cli_progress("block bootstrap of the parameters", 1.0, NULL);
  if (rc) {
    char buf[1024];
    fprintf(stderr, "deapfit: warning: no block-bootstrap covariance (%s); only the fit's "
                    "noise-only covariance, too narrow for real data, is available\n",
            deap_error_format(&err, buf, sizeof buf));
  }
  return rc;
}

int cli_uq_run(const deap_params *p, const deap_scene *scene, const deap_uq_options *opt,
               deap_param_dist *dist, deap_uq_result *res) {
  deap_error err;
  deap_error_clear(&err);
  int rc = p ? deap_uq_noise_only(p, dist, &err) : 0;
  if (rc) {
    cli_print_error(&err);
    return CLI_ESIM;
  }
  deap_uq_options o = opt ? *opt : deap_uq_default_options();
  if (cli_progress_on() && !o.progress) o.progress = cli_progress;
  rc = deap_uq_propagate(dist, scene, &o, res, &err);
  cli_progress_end();
  if (rc) {
    cli_print_error(&err);
    return rc == DEAP_ESCENE ? CLI_EINPUT : CLI_ESIM;
  }
  return CLI_OK;
}

/* the SI prefix that puts |v| in [1, 1000) (none for margins, unitless) */
static void scaled(double v, const char *unit, double *scale, const char **prefix) {
  static const char *const pre[] = {"", "m", "u", "n", "p"};
  int k = 0;
  while (unit[0] && k < 4 && fabs(v) > 0 && fabs(v) * pow(1e3, k) < 1) k++;
  *scale = pow(1e3, k);
  *prefix = pre[k];
}

static void print_output(FILE *out, const char *what, const char *unit, const deap_uq_output *o,
                         int mc, int n_samples, int stopped) {
  if (!isfinite(o->value)) return;
  double s;
  const char *pre;
  scaled(o->value, unit, &s, &pre);
  if (!mc && !isfinite(o->sd_delta)) {
    fprintf(out, "  %-22s %10.4g %s%-2s no 95%% interval: the delta method's difference runs did "
            "not simulate\n", what, o->value * s, pre, unit);
    return;
  }
  if (mc && stopped) {
    fprintf(out, "  %-22s %10.4g %s%-2s no 95%% interval: the Monte Carlo stopped early\n", what,
            o->value * s, pre, unit);
    return;
  }
  if (mc && o->too_few_samples) {
    fprintf(out, "  %-22s %10.4g %s%-2s no 95%% interval: %zu of %d samples simulated (fewer "
            "than %.0f%%)\n", what, o->value * s, pre, unit, o->n_valid, n_samples,
            100 * DEAP_UQ_MIN_SAMPLE_SHARE);
    return;
  }
  const double lo = mc ? o->ci95_mc[0] : o->value - 1.96 * o->sd_delta;
  const double hi = mc ? o->ci95_mc[1] : o->value + 1.96 * o->sd_delta;
  fprintf(out, "  %-22s %10.4g %s%-2s 95%% [%.4g, %.4g]  sd %.3g (delta %.3g)%s\n", what,
          o->value * s, pre, unit, lo * s, hi * s, (mc ? o->sd_mc : o->sd_delta) * s,
          o->sd_delta * s, o->nonlinear ? "  NONLINEAR: delta and Monte Carlo disagree" : "");
}

void cli_uq_print(FILE *out, const deap_param_dist *d, const deap_uq_result *r) {
  const int mc = r->n_samples > 0;
  const deap_uq_output *e = &r->out[DEAP_UQ_ENERGY_HARVESTED];
  double s;
  const char *pre;
  scaled(e->value, "J", &s, &pre);
  if (!mc && !isfinite(e->sd_delta))
    fprintf(out, "\nEnergy harvested per cycle: %.4g %sJ, no 95%% interval: the delta method's "
            "difference runs did not simulate\n", e->value * s, pre);
  else if (mc && r->stopped_early)
    fprintf(out, "\nEnergy harvested per cycle: %.4g %sJ, no 95%% interval: more than %.0f%% of "
            "the samples failed to simulate\n", e->value * s, pre, 100 * (1 - DEAP_UQ_MIN_SAMPLE_SHARE));
  else if (mc && e->too_few_samples)
    fprintf(out, "\nEnergy harvested per cycle: %.4g %sJ, no 95%% interval: %zu of %d samples "
            "simulated (fewer than %.0f%%)\n", e->value * s, pre, e->n_valid, r->n_samples,
            100 * DEAP_UQ_MIN_SAMPLE_SHARE);
  else
    fprintf(out, "\nEnergy harvested per cycle: %.4g %sJ, 95%% interval [%.4g, %.4g] %sJ\n",
            e->value * s, pre, (mc ? e->ci95_mc[0] : e->value - 1.96 * e->sd_delta) * s,
            (mc ? e->ci95_mc[1] : e->value + 1.96 * e->sd_delta) * s, pre);
  fprintf(out, "Uncertainty (%s, %s parameter covariance%s):\n",
          mc ? "Monte Carlo" : "delta method", deap_uq_method_name(d->method),
          d->method == DEAP_UQ_NOISE_ONLY ? ": iid residuals assumed, too narrow for real data" : "");
  if (mc) fprintf(out, "  %d samples, seed-reproducible, %d failed to simulate%s\n", r->n_samples,
                  r->n_failed, r->mc_quasi_static ? "; samples quasi-static, corrected by the "
                                                    "centre's inertia effect" : "");
  if (mc && r->stopped_early)
    fprintf(out, "  stopped early: more than %d of the %d samples failed, so no interval could rest "
            "on %.0f%% of them\n", r->n_failed - 1, r->n_samples, 100 * DEAP_UQ_MIN_SAMPLE_SHARE);
  if (mc && r->n_over_budget > 0)
    fprintf(out, "  %d samples stopped at their budget of %ld ODE steps (counted as failed)\n",
            r->n_over_budget, r->sample_max_steps);
  static const char *const label[DEAP_UQ_N_OUTPUTS] = {
      "energy converted", "energy harvested", "Cmax", "Cmin", "power", "margin rupture",
      "margin breakdown", "margin pull-in", "margin loss-of-tension"};
  static const char *const unit[DEAP_UQ_N_OUTPUTS] = {"J", "J", "F", "F", "W", "", "", "", ""};
  for (int k = 0; k < DEAP_UQ_N_OUTPUTS; k++)
    print_output(out, label[k], unit[k], &r->out[k], mc, r->n_samples, r->stopped_early);
  if (e->n_top > 0) {
    fprintf(out, "  energy variance from:");
    for (int t = 0; t < e->n_top; t++) {
      char name[16];
      fprintf(out, " %s %.0f%%", deap_uq_param_name((size_t)e->top_param[t], name, sizeof name),
              100 * e->top_share[t]);
    }
    fprintf(out, "\n");
  }
  if (mc && !r->stopped_early) {
    fprintf(out, "  share of samples crossing a limit:");
    for (int l = 0; l < DEAP_N_LIMITS; l++)
      fprintf(out, " %s %.1f%%;", deap_limit_name(l), 100 * r->limit_fraction[l]);
    fprintf(out, "\n");
  }
  if (d->note[0]) fprintf(out, "  parameters: %s\n", d->note);
  fprintf(out, "  %s\n", r->extrapolation.note);
  /* a reduction kept although its bound exceeds the tolerance (asked for, or a dynamic run over
   * its step budget): the model's own error may dwarf the parameter intervals */
  const deap_uq_output *c = &r->out[DEAP_UQ_ENERGY_CONVERTED];
  const double half = 0.5 * (mc ? c->ci95_mc[1] - c->ci95_mc[0] : 2 * 1.96 * c->sd_delta);
  const double bound = r->centre.error_bound_J;
  if (isfinite(bound) && bound > half) {
    scaled(bound, "J", &s, &pre);
    fprintf(out, "  fidelity: the energies carry a model-reduction bound of %.3g %sJ, more than "
            "the half-width of their intervals, which cover the parameter uncertainty only (see "
            "the fidelity warnings)\n", bound * s, pre);
  }
}

char *cli_json_attach(char *doc, const char *key, char *value) {
  char *end = doc && value ? strrchr(doc, '}') : NULL;
  if (!end) {
    free(doc);
    free(value);
    return NULL;
  }
  *end = '\0';
  const size_t n = strlen(doc) + strlen(key) + strlen(value) + 16;
  char *out = malloc(n);
  if (out) snprintf(out, n, "%s,\n\"%s\": %s\n}", doc, key, value);
  free(doc);
  free(value);
  return out;
}
