/* `deapfit check --against NAME --tensile F...` where NAME is a bundled literature set made of
 * curves (datasets/literature/NAME/): the batch's loading stress against the published curves
 * (deap_check_against_curves). The work is in src/check_curves.c. */
#define _POSIX_C_SOURCE 200809L
#include "cli.h"
#include "cli_qa.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

/* The bundled curve sets: the file (under the literature directory) and how to read it. */
static const struct {
  const char *name, *file, *columns, *source;
} curve_sets[] = {
    {"hossain2012-curves", "hossain2012-curves/cyclic-loading.csv", "skip,stretch,stress[Pa],skip",
     "Hossain, Vu, Steinmann, Comput. Mater. Sci. 59 (2012) 65-74, digitised by "
     "miguelmaso/2026-ViscousPolyconvex (27ccc82, MIT)"},
};

int cli_curves_find(const char *name) {
  for (size_t i = 0; i < sizeof curve_sets / sizeof curve_sets[0]; i++)
    if (!strcmp(name, curve_sets[i].name)) return (int)i;
  return -1;
}

int cli_curves_check(int set, const char *lit_dir, const deap_record *const *recs, size_t n,
                     int json) {
  char path[4096];
  snprintf(path, sizeof path, "%s/%s", lit_dir, curve_sets[set].file);
  deap_read_options o = deap_read_default_options();
  o.columns = curve_sets[set].columns;
  deap_record **pub = NULL;
  size_t n_pub = 0;
  deap_error err;
  deap_error_clear(&err);
  if (deap_record_read_set(path, &o, &pub, &n_pub, &err)) {
    cli_print_error(&err);
    return CLI_EINPUT;
  }
  deap_curve_check c;
  int rc = deap_check_against_curves((const deap_record *const *)pub, n_pub, recs, n, NULL, &c,
                                     &err);
  deap_record_set_free(pub, n_pub);
  if (rc) {
    cli_print_error(&err);
    return CLI_EINPUT;
  }
  const char *v = c.covered ? deap_verdict_name(c.verdict) : "NOT COVERED";
  if (json) {
    printf("{\n  \"schema\": \"deapfit.check-curves/1\",\n  \"set\": \"%s\",\n  \"verdict\": \"%s\",\n"
           "  \"covered\": %s,\n  \"published_curves\": %zu,\n  \"batch_curves_compared\": %zu,\n"
           "  \"points\": %zu,\n",
           curve_sets[set].name, c.covered ? deap_verdict_name(c.verdict) : "not covered",
           c.covered ? "true" : "false", c.n_published, c.n_batch_curves, c.n_points);
    if (c.covered)
      printf("  \"median_log_ratio\": %.8g,\n  \"worst_log_ratio\": %.8g,\n  \"sigma_pub\": %.8g,\n"
             "  \"sigma_pub_dof\": %zu,\n  \"warn\": %.8g,\n  \"fail\": %.8g,\n"
             "  \"stretch_range\": [%.4g, %.4g],\n",
             c.median_log_ratio, c.worst_log_ratio, c.sigma_pub, c.dof_pub, c.warn, c.fail,
             c.stretch_lo, c.stretch_hi);
    printf("  \"band\": \"z x the pooled within-point sd of ln stress among the published "
           "specimens (z %g WARN, %g FAIL), not shrunk by the batch size\"\n}\n",
           c.options.z_warn, c.options.z_fail);
  } else {
    printf("Within the published range of VHB 4910? against %s (%zu published curves: %s): %s\n",
           curve_sets[set].name, c.n_published, curve_sets[set].source, v);
    if (!c.covered) {
      printf("  no batch curve at a published loading rate (+-%.0f %%) reaching stretch 1.2 where "
             "two published curves are: not judged\n", 100 * c.options.rate_tol);
    } else {
      printf("  loading stress, median ln(batch / published geometric mean) %+.4f (x%.3f) over %zu "
             "points of %zu batch curves (stretch %.2g-%.2g, the published rates +-%.0f %%); "
             "worst point %+.4f\n",
             c.median_log_ratio, exp(c.median_log_ratio), c.n_points, c.n_batch_curves,
             c.stretch_lo, c.stretch_hi, 100 * c.options.rate_tol, c.worst_log_ratio);
      printf("  band: the spread between the published specimens, pooled sd of ln stress %.4f "
             "(%zu degrees of freedom; specimen scatter and digitisation error together): WARN "
             "beyond +-%.3f (%g sd), FAIL beyond +-%.3f (%g sd)\n",
             c.sigma_pub, c.dof_pub, c.warn, c.options.z_warn, c.fail, c.options.z_fail);
    }
  }
  return !c.covered ? CLI_OK : c.verdict == DEAP_FAIL ? CLI_QA_FAIL
                             : c.verdict == DEAP_WARN ? CLI_QA_WARN : CLI_OK;
}
