/* A control chart of batch checks against one reference: individual points beyond the FAIL
 * limit and an EWMA with its exact time-varying limit (check.h). */
#include "deapfit/check.h"
#include "internal.h"

#include <math.h>
#include <string.h>

deap_ewma_options deap_ewma_default_options(void) {
  return (deap_ewma_options){.lambda = 0.2, .limit = 3.0};
}

int deap_qa_history(const deap_reference *ref, const deap_qa_report *const *reports, size_t n,
                    const deap_ewma_options *opt, deap_history *h, deap_error *err) {
  const deap_ewma_options o = opt ? *opt : deap_ewma_default_options();
  memset(h, 0, sizeof *h);
  if (n > DEAP_HISTORY_MAX)
    return DEAP_FAIL(err, DEAP_EINVAL, "history: at most %d batches, got %zu", DEAP_HISTORY_MAX, n);
  if (!(o.lambda > 0 && o.lambda <= 1) || !(o.limit > 0))
    return DEAP_FAIL(err, DEAP_EINVAL, "history: lambda in (0, 1] and limit > 0 expected (got %g, %g)",
                     o.lambda, o.limit);
  h->n = n;
  h->options = o;
  for (int m = 0; m < DEAP_REF_N_MEASURES; m++) {
    const double sd = ref->scatter[m].sd;
    double E = 0, vb[DEAP_HISTORY_MAX], vr[DEAP_HISTORY_MAX];
    size_t k = 0; /* covered batches so far */
    for (size_t i = 0; i < n; i++) {
      const deap_qa_criterion *c = &reports[i]->crit[m];
      deap_history_point *p = &h->pt[i][m];
      p->covered = c->covered;
      p->mean = p->ewma = p->ewma_limit = p->point_limit = NAN;
      if (!c->covered) continue;
      p->mean = c->batch_mean;
      p->point_limit = c->fail;
      p->flag_point = !(fabs(c->batch_mean) <= c->fail);
      vb[k] = sd * sd / (double)c->n;
      vr[k] = fmax(c->band_sd * c->band_sd - vb[k], 0);
      k++;
      E = o.lambda * c->batch_mean + (1 - o.lambda) * E;
      double own = 0, common = 0;
      for (size_t j = 0; j < k; j++) {
        const double cj = o.lambda * pow(1 - o.lambda, (double)(k - 1 - j));
        own += cj * cj * vb[j];
        common += cj * sqrt(vr[j]);
      }
      p->ewma = E;
      p->ewma_limit = o.limit * sqrt(own + common * common);
      p->flag_drift = !(fabs(E) <= p->ewma_limit);
      if ((p->flag_point || p->flag_drift) && !h->first_flag[m]) h->first_flag[m] = i + 1;
      if (p->flag_drift && !h->first_drift[m]) h->first_drift[m] = i + 1;
    }
  }
  return 0;
}
