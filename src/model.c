/* Yeoh hyperelasticity in the three homogeneous modes (model.md section 1). */
#include "deapfit/model.h"
#include "deapfit/error.h"

#include <math.h>
#include <string.h>
#include <strings.h>

/* uniaxial (l, l^-1/2, l^-1/2) */
static double uni_I1(double l) { return l * l + 2.0 / l; }
static double uni_dI1(double l) { return 2.0 * l - 2.0 / (l * l); }
static double uni_f(double l) { return 2.0 * (l - 1.0 / (l * l)); }
static double uni_df(double l) { return 2.0 * (1.0 + 2.0 / (l * l * l)); }
/* equibiaxial (l, l, l^-2) */
/* powers by multiplication: pow() is the slowest step of a fit's inner loop */
static double inv2(double l) { return 1.0 / (l * l); }
static double bi_I1(double l) { const double q = inv2(l); return 2.0 * l * l + q * q; }
static double bi_dI1(double l) { const double q = inv2(l); return 4.0 * l - 4.0 * q * q / l; }
static double bi_f(double l) { const double q = inv2(l); return 2.0 * (l - q * q / l); }
static double bi_df(double l) { const double q = inv2(l); return 2.0 * (1.0 + 5.0 * q * q * q); }
/* pure shear (l, 1, 1/l) */
static double ps_I1(double l) { return l * l + 1.0 + 1.0 / (l * l); }
static double ps_dI1(double l) { return 2.0 * l - 2.0 / (l * l * l); }
static double ps_f(double l) { return 2.0 * (l - 1.0 / (l * l * l)); }
static double ps_df(double l) { return 2.0 * (1.0 + 3.0 / (l * l * l * l)); }

static const deap_mode_desc mode_table[DEAP_N_MODES] = {
    [DEAP_MODE_UNIAXIAL] = {.name = "uniaxial", .I1 = uni_I1, .dI1 = uni_dI1, .factor = uni_f,
                            .dfactor = uni_df},
    [DEAP_MODE_EQUIBIAXIAL] = {.name = "equibiaxial", .I1 = bi_I1, .dI1 = bi_dI1,
                               .factor = bi_f, .dfactor = bi_df},
    [DEAP_MODE_PURE_SHEAR] = {.name = "pure-shear", .I1 = ps_I1, .dI1 = ps_dI1, .factor = ps_f,
                              .dfactor = ps_df},
};

const deap_mode_desc *deap_mode_get(deap_mode mode) {
  if ((int)mode < 0 || (int)mode >= DEAP_N_MODES) return NULL;
  return &mode_table[mode];
}

int deap_mode_parse(const char *name, deap_mode *mode) {
  static const struct { const char *name; deap_mode mode; } alias[] = {
      {"uniaxial", DEAP_MODE_UNIAXIAL},       {"uni", DEAP_MODE_UNIAXIAL},
      {"equibiaxial", DEAP_MODE_EQUIBIAXIAL}, {"biaxial", DEAP_MODE_EQUIBIAXIAL},
      {"pure-shear", DEAP_MODE_PURE_SHEAR},   {"pure_shear", DEAP_MODE_PURE_SHEAR},
      {"planar", DEAP_MODE_PURE_SHEAR},
  };
  if (!name) return DEAP_EINVAL;
  for (size_t i = 0; i < sizeof alias / sizeof alias[0]; i++)
    if (strcasecmp(name, alias[i].name) == 0) {
      *mode = alias[i].mode;
      return DEAP_OK;
    }
  return DEAP_EINVAL;
}

double deap_yeoh_stress(deap_mode mode, const double C[DEAP_YEOH_N], double stretch,
                        double dC[DEAP_YEOH_N], double *dl) {
  const deap_mode_desc *m = deap_mode_get(mode);
  if (!m) return NAN;
  const double x = m->I1(stretch) - 3.0;
  const double f = m->factor(stretch);
  const double wp = C[0] + 2.0 * C[1] * x + 3.0 * C[2] * x * x; /* W'(I1) */
  if (dC) {
    dC[0] = f;
    dC[1] = 2.0 * f * x;
    dC[2] = 3.0 * f * x * x;
  }
  if (dl) {
    const double wpp = 2.0 * C[1] + 6.0 * C[2] * x; /* W''(I1) */
    *dl = m->dfactor(stretch) * wp + f * wpp * m->dI1(stretch);
  }
  return f * wp;
}

double deap_yeoh_energy(const double C[DEAP_YEOH_N], double I1) {
  const double x = I1 - 3.0;
  return x * (C[0] + x * (C[1] + x * C[2]));
}

double deap_drucker_tangent(deap_mode mode, const double C[DEAP_YEOH_N], double stretch) {
  /* Kirchhoff stress in the loading direction tau = l * P (J = 1); tangent d tau / d ln l
   * = l * (P + l dP/dl). */
  double dPdl;
  const double P = deap_yeoh_stress(mode, C, stretch, NULL, &dPdl);
  return stretch * (P + stretch * dPdl);
}

double deap_material_g_inf(const deap_material *mat) {
  double s = 0.0;
  for (int k = 0; k < mat->n_prony; k++) s += mat->g[k];
  return 1.0 - s;
}

size_t deap_material_n_params(const deap_material *mat) {
  return (size_t)(DEAP_YEOH_N + 2 * mat->n_prony);
}
