/* Yeoh hyperelasticity in the three homogeneous modes (model.md section 1). */
#include "deapfit/model.h"
#include "deapfit/error.h"
#include "internal.h"

#include <math.h>
#include <string.h>
#include <strings.h>

/* Kinematics of each mode with one reciprocal r = 1/l (a division costs more than the rest;
 * powers by multiplication, pow() would be slower still): I1 - 3, dI1/dl, and the factor f and
 * df/dl of P = f(l) W'(I1). One definition, used by the descriptors, the stress, the basis and
 * the Drucker tangent. */
typedef struct kin {
  double x, dI1, f, df;
} kin;

static DEAP_ALWAYS_INLINE kin kinematics(deap_mode mode, double l) {
  const double r = 1.0 / l, r2 = r * r;
  switch (mode) {
  case DEAP_MODE_UNIAXIAL: /* (l, l^-1/2, l^-1/2): I1 = l^2 + 2/l */
    return (kin){l * l + 2.0 * r - 3.0, 2.0 * l - 2.0 * r2, 2.0 * (l - r2), 2.0 * (1.0 + 2.0 * r2 * r)};
  case DEAP_MODE_EQUIBIAXIAL: { /* (l, l, l^-2): I1 = 2 l^2 + l^-4 */
    const double r4 = r2 * r2;
    return (kin){2.0 * l * l + r4 - 3.0, 4.0 * l - 4.0 * r4 * r, 2.0 * (l - r4 * r),
                 2.0 * (1.0 + 5.0 * r4 * r2)};
  }
  default: /* pure shear (l, 1, 1/l): I1 = l^2 + 1 + l^-2 */
    return (kin){l * l + r2 - 2.0, 2.0 * l - 2.0 * r2 * r, 2.0 * (l - r2 * r), 2.0 * (1.0 + 3.0 * r2 * r2)};
  }
}

#define MODE_FUNCS(PFX, MODE)                                                                   \
  static double PFX##_I1(double l) { return kinematics(MODE, l).x + 3.0; }                     \
  static double PFX##_dI1(double l) { return kinematics(MODE, l).dI1; }                        \
  static double PFX##_f(double l) { return kinematics(MODE, l).f; }                            \
  static double PFX##_df(double l) { return kinematics(MODE, l).df; }
MODE_FUNCS(uni, DEAP_MODE_UNIAXIAL)
MODE_FUNCS(bi, DEAP_MODE_EQUIBIAXIAL)
MODE_FUNCS(ps, DEAP_MODE_PURE_SHEAR)
#undef MODE_FUNCS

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

/* A loop over rows written once per mode (LOOP(MODE) with a constant MODE), so that the
 * kinematics inline into each copy: for the per-row passes of a fit. */
#define PER_MODE(LOOP)                                                                          \
  switch (mode) {                                                                              \
  case DEAP_MODE_UNIAXIAL: LOOP(DEAP_MODE_UNIAXIAL) break;                                      \
  case DEAP_MODE_EQUIBIAXIAL: LOOP(DEAP_MODE_EQUIBIAXIAL) break;                                \
  default: LOOP(DEAP_MODE_PURE_SHEAR) break;                                                    \
  }

/* Stress and derivatives of a valid mode (inlined with a constant mode where that pays). */
static DEAP_ALWAYS_INLINE double yeoh_eval(deap_mode mode, const double C[DEAP_YEOH_N], double stretch,
                                           double dC[DEAP_YEOH_N], double *dl) {
  const kin k = kinematics(mode, stretch);
  const double x = k.x, f = k.f;
  const double wp = C[0] + 2.0 * C[1] * x + 3.0 * C[2] * x * x; /* W'(I1) */
  if (dC) {
    dC[0] = f;
    dC[1] = 2.0 * f * x;
    dC[2] = 3.0 * f * x * x;
  }
  if (dl) {
    const double wpp = 2.0 * C[1] + 6.0 * C[2] * x; /* W''(I1) */
    *dl = k.df * wp + f * wpp * k.dI1;
  }
  return f * wp;
}

double deap_yeoh_stress(deap_mode mode, const double C[DEAP_YEOH_N], double stretch,
                        double dC[DEAP_YEOH_N], double *dl) {
  if (!deap_mode_get(mode)) return NAN;
  return yeoh_eval(mode, C, stretch, dC, dl);
}

int deap_yeoh_basis(deap_mode mode, const double *restrict stretch, size_t n,
                    double *restrict b0, double *restrict b1, double *restrict b2) {
  if (!deap_mode_get(mode) || (n > 0 && (!stretch || !b0 || !b1 || !b2))) return DEAP_EINVAL;
#define BASIS_LOOP(MODE)                                                                        \
  for (size_t i = 0; i < n; i++) {                                                             \
    const kin k = kinematics(MODE, stretch[i]);                                                \
    b0[i] = k.f;                                                                               \
    b1[i] = 2.0 * k.f * k.x;                                                                   \
    b2[i] = 3.0 * k.f * k.x * k.x;                                                             \
  }
  PER_MODE(BASIS_LOOP);
#undef BASIS_LOOP
  return DEAP_OK;
}

double deap_yeoh_energy(const double C[DEAP_YEOH_N], double I1) {
  const double x = I1 - 3.0;
  return x * (C[0] + x * (C[1] + x * C[2]));
}

/* Kirchhoff stress in the loading direction tau = l * P (J = 1); tangent d tau / d ln l
 * = l * (P + l dP/dl). */
static DEAP_ALWAYS_INLINE double drucker_at(deap_mode mode, const double C[DEAP_YEOH_N], double l) {
  double dPdl;
  const double P = yeoh_eval(mode, C, l, NULL, &dPdl);
  return l * (P + l * dPdl);
}

double deap_drucker_tangent(deap_mode mode, const double C[DEAP_YEOH_N], double stretch) {
  if (!deap_mode_get(mode)) return NAN;
  return drucker_at(mode, C, stretch);
}

int deap_drucker_tangents(deap_mode mode, const double C[DEAP_YEOH_N], const double *stretch,
                          size_t n, double *out) {
  if (!deap_mode_get(mode) || (n > 0 && (!stretch || !out))) return DEAP_EINVAL;
#define TANGENT_LOOP(MODE) \
  for (size_t i = 0; i < n; i++) out[i] = drucker_at(MODE, C, stretch[i]);
  PER_MODE(TANGENT_LOOP);
#undef TANGENT_LOOP
  return DEAP_OK;
}

double deap_material_g_inf(const deap_material *mat) {
  double s = 0.0;
  for (int k = 0; k < mat->n_prony; k++) s += mat->g[k];
  return 1.0 - s;
}

size_t deap_material_n_params(const deap_material *mat) {
  return (size_t)(DEAP_YEOH_N + 2 * mat->n_prony);
}
