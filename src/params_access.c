/* The opaque parameter set of the public API: allocation and getters over src/params_internal.h. */
#include "params_internal.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

deap_params *deap_params_alloc(void) {
  deap_params *p = malloc(sizeof *p);
  if (p) deap_params_init(p);
  return p;
}

void deap_params_free(deap_params *p) { free(p); }

const deap_material *deap_params_material(const deap_params *p) { return &p->material; }

size_t deap_params_count(const deap_params *p) { return p->n_fit_params; }

const char *deap_params_name(const deap_params *p, size_t i) {
  return i < p->n_fit_params ? p->names[i] : NULL;
}

static int fitted_index(const deap_params *p, const char *name) {
  for (size_t i = 0; i < p->n_fit_params; i++)
    if (strcmp(p->names[i], name) == 0) return (int)i;
  return -1;
}

/* A material parameter by name: value and standard error from the material block, which both the
 * fit and the file reader fill. Returns 0, or -1 when name is not one. */
static int material_value(const deap_params *p, const char *name, double *value, double *se) {
  static const char *yeoh[DEAP_YEOH_N] = {"C10", "C20", "C30"};
  const double C[DEAP_YEOH_N] = {p->material.C10, p->material.C20, p->material.C30};
  for (int i = 0; i < DEAP_YEOH_N; i++)
    if (strcmp(name, yeoh[i]) == 0) {
      *value = C[i];
      *se = p->stderr_C[i];
      return 0;
    }
  if (strcmp(name, "g_inf") == 0) {
    *value = deap_material_g_inf(&p->material);
    *se = p->stderr_g_inf;
    return 0;
  }
  for (int k = 0; k < p->material.n_prony; k++) {
    char g[16], tau[16];
    snprintf(g, sizeof g, "g_%d", k + 1);
    snprintf(tau, sizeof tau, "tau_%d", k + 1);
    if (strcmp(name, g) == 0 || strcmp(name, tau) == 0) {
      const int is_g = name[0] == 'g';
      *value = is_g ? p->material.g[k] : p->material.tau[k];
      *se = is_g ? p->stderr_g[k] : p->stderr_tau[k];
      return 0;
    }
  }
  return -1;
}

int deap_params_get(const deap_params *p, const char *name, double *value, double *std_error,
                    int *identifiable) {
  if (!name) return DEAP_EINVAL;
  double v = NAN, se = NAN;
  const int i = fitted_index(p, name);
  if (material_value(p, name, &v, &se) != 0) {
    if (i < 0) return DEAP_EINVAL;
    v = p->value[i];
    se = p->std_error[i];
  }
  if (value) *value = v;
  if (std_error) *std_error = se;
  if (identifiable) *identifiable = i >= 0 ? p->identifiable[i] != 0 : 1;
  return DEAP_OK;
}

int deap_params_covariance(const deap_params *p, double *buf, size_t n, size_t *needed) {
  const size_t m = p->n_fit_params;
  if (needed) *needed = m * m;
  if (!p->has_covariance || m == 0) return DEAP_EDATA;
  if (!buf || n < m * m) return DEAP_EINVAL;
  for (size_t a = 0; a < m; a++)
    for (size_t b = 0; b < m; b++) buf[a * m + b] = p->covariance[a * DEAP_MAX_FIT_PARAMS + b];
  return DEAP_OK;
}

double deap_params_cost(const deap_params *p) { return p->cost; }
double deap_params_rms(const deap_params *p) { return p->rms_Pa; }
double deap_params_r2(const deap_params *p) { return p->r2; }
int deap_params_converged(const deap_params *p) { return p->converged; }
const char *deap_params_backend(const deap_params *p) { return p->backend; }
size_t deap_params_n_inputs(const deap_params *p) { return p->n_inputs; }
const char *deap_params_warnings(const deap_params *p) { return p->warnings; }
