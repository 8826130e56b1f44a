/* Finite-element input cards of a material (deapfit/fe_export.h): Abaqus keyword format (which
 * CalculiX reads only in part: the card says what it ignores) and Ansys APDL. Every convention the numbers depend on is written on the card as a
 * comment: which moduli, the compressibility, the units, the formulation of the fit. */
#include "deapfit/fe_export.h"
#include "deapfit/version.h"
#include "internal.h"

#include <ctype.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>

/* A unit system: what one Pa and one kg/m^3 are in it. */
typedef struct fe_units_desc {
  const char *name;
  double stress_per_Pa, density_per_kg_m3;
  const char *stress_unit, *density_unit;
} fe_units_desc;

/* 1 MPa = 1e6 Pa; 1 kg/m^3 = 1e-3 tonne / 1e9 mm^3 = 1e-12 tonne/mm^3. */
static const fe_units_desc units_table[] = {
    [DEAP_FE_UNITS_SI] = {"SI", 1.0, 1.0, "Pa", "kg/m^3"},
    [DEAP_FE_UNITS_MM_N_S] = {"mm-N-s", 1e-6, 1e-12, "MPa", "tonne/mm^3"},
    [DEAP_FE_UNITS_MM_TONNE_S] = {"mm-tonne-s", 1e-6, 1e-12, "MPa", "tonne/mm^3"},
};
#define N_UNITS (sizeof units_table / sizeof units_table[0])

/* A growing text; on allocation failure it stays failed and the export returns DEAP_ENOMEM. */
typedef struct text_buf {
  char *s;
  size_t len, cap;
  int failed;
} text_buf;

DEAP_PRINTF(2, 3) static void put(text_buf *b, const char *fmt, ...) {
  if (b->failed) return;
  va_list ap;
  va_start(ap, fmt);
  const int n = vsnprintf(NULL, 0, fmt, ap);
  va_end(ap);
  if (n < 0) {
    b->failed = 1;
    return;
  }
  if (b->len + (size_t)n + 1 > b->cap) {
    size_t cap = b->cap ? b->cap : 1024;
    while (cap < b->len + (size_t)n + 1) cap *= 2;
    char *s = realloc(b->s, cap);
    if (!s) {
      b->failed = 1;
      return;
    }
    b->s = s;
    b->cap = cap;
  }
  va_start(ap, fmt);
  vsnprintf(b->s + b->len, b->cap - b->len, fmt, ap);
  va_end(ap);
  b->len += (size_t)n;
}

/* The numbers of a card, converted to the target units and moduli convention. */
typedef struct fe_card {
  double C[DEAP_YEOH_N]; /* written Yeoh constants (stress unit) */
  double D1;             /* written D1 (1 / stress unit) */
  double mu0, K0;        /* instantaneous shear and bulk moduli (stress unit) */
  double g_inf;
  double density; /* NAN: not written */
  const fe_units_desc *u;
} fe_card;

/* Number format of every written value: 12 significant digits survive any reader. */
#define NUM "%.12g"

/* the smallest g_inf exported: below it the printed g_i (12 digits each) may sum to 1 */
#define DEAP_FE_MIN_G_INF 1e-9

deap_fe_options deap_fe_default_options(void) {
  return (deap_fe_options){.format = DEAP_FE_ABAQUS,
                           .units = DEAP_FE_UNITS_SI,
                           .moduli = DEAP_FE_MODULI_INSTANTANEOUS,
                           .bulk = DEAP_FE_BULK_ELASTIC,
                           .bulk_ratio = 1000.0,
                           .density_kg_m3 = NAN,
                           .material_name = "DEAPFIT",
                           .source = NULL,
                           .material_id = 1,
                           .not_identifiable = 0};
}

int deap_fe_format_parse(const char *name, deap_fe_format *format) {
  if (!name || !format) return DEAP_EINVAL;
  if (!strcasecmp(name, "abaqus") || !strcasecmp(name, "calculix")) *format = DEAP_FE_ABAQUS;
  else if (!strcasecmp(name, "ansys")) *format = DEAP_FE_ANSYS;
  else return DEAP_EINVAL;
  return DEAP_OK;
}

int deap_fe_units_parse(const char *name, deap_fe_units *units) {
  if (!name || !units) return DEAP_EINVAL;
  for (size_t i = 0; i < N_UNITS; i++)
    if (!strcasecmp(name, units_table[i].name)) {
      *units = (deap_fe_units)i;
      return DEAP_OK;
    }
  return DEAP_EINVAL;
}

const char *deap_fe_formulation_warning(const deap_material *mat) {
  if (!mat || mat->n_prony <= 0 || mat->formulation == DEAP_FORM_QLV_CAUCHY) return NULL;
  return "this parameter set was fitted with QLV on the nominal stress; Abaqus and Ansys relax "
         "the deviatoric Kirchhoff stress (QLV on the Cauchy stress in homogeneous tests), which "
         "agrees for a step in stretch but differs by 13-58 % of peak on the ramps of the VHB 4910 "
         "tests: refit with the Cauchy formulation for an FE model that reproduces the tests";
}

static int check_name(const char *name, deap_error *err) {
  const size_t n = name ? strlen(name) : 0;
  int ok = n > 0 && n <= 64 && isalpha((unsigned char)name[0]);
  for (size_t i = 0; ok && i < n; i++)
    ok = isalnum((unsigned char)name[i]) || name[i] == '_' || name[i] == '-';
  if (!ok)
    return DEAP_FAIL(err, DEAP_EINVAL,
                     "option material_name: '%s' is not a material name (letters, digits, '_' or "
                     "'-', starting with a letter, at most 64 characters)",
                     name ? name : "");
  return DEAP_OK;
}

static int check_material(const deap_material *mat, deap_error *err) {
  if (!(isfinite(mat->C10) && mat->C10 > 0) || !isfinite(mat->C20) || !isfinite(mat->C30))
    return DEAP_FAIL(err, DEAP_EINVAL,
                     "the material has no usable Yeoh constants (C10 = %g, C20 = %g, C30 = %g Pa; "
                     "C10 must be finite and > 0)",
                     mat->C10, mat->C20, mat->C30);
  if (mat->n_prony < 0 || mat->n_prony > DEAP_MAX_PRONY)
    return DEAP_FAIL(err, DEAP_EINVAL, "the material has %d Prony terms (0 to %d)", mat->n_prony,
                     DEAP_MAX_PRONY);
  double sum = 0;
  for (int k = 0; k < mat->n_prony; k++) {
    if (!(mat->g[k] >= 0 && mat->g[k] <= 1) || !(isfinite(mat->tau[k]) && mat->tau[k] > 0))
      return DEAP_FAIL(err, DEAP_EINVAL,
                       "Prony term %d: g = %g, tau = %g s (need 0 <= g <= 1, "
                       "tau > 0)",
                       k + 1, mat->g[k], mat->tau[k]);
    sum += mat->g[k];
  }
  if (sum > 1 + 1e-12)
    return DEAP_FAIL(err, DEAP_EINVAL, "the Prony moduli sum to %.12g > 1 (g_inf < 0)", sum);
  return DEAP_OK;
}

/* The converted numbers; refuses the combinations no reader would interpret as intended. */
static int make_card(const deap_material *mat, const deap_fe_options *opt, fe_card *c,
                     deap_error *err) {
  if ((unsigned)opt->units >= N_UNITS ||
      (opt->format != DEAP_FE_ABAQUS && opt->format != DEAP_FE_ANSYS))
    return DEAP_FAIL(err, DEAP_EINVAL, "option units or format out of range");
  if (!(opt->bulk_ratio > 1) || !isfinite(opt->bulk_ratio))
    return DEAP_FAIL(err, DEAP_EINVAL, "option bulk_ratio: K0/mu0 = %g must be finite and > 1",
                     opt->bulk_ratio);
  int rc = check_material(mat, err);
  if (!rc) rc = check_name(opt->material_name, err);
  if (!rc && !(opt->material_id >= 1))
    rc = DEAP_FAIL(err, DEAP_EINVAL, "option material_id: %d is not an Ansys material number "
                   "(a whole number >= 1)", opt->material_id);
  if (rc) return rc;
  c->u = &units_table[opt->units];
  c->g_inf = deap_material_g_inf(mat);
  const int long_term = opt->moduli == DEAP_FE_MODULI_LONG_TERM && mat->n_prony > 0;
  if (long_term && opt->format == DEAP_FE_ANSYS)
    return DEAP_FAIL(err, DEAP_EINVAL,
                     "option moduli: Ansys reads TB,HYPER beside TB,PRONY as "
                     "instantaneous constants; long-term moduli apply to the Abaqus format only");
  if (long_term && !(c->g_inf > 0))
    return DEAP_FAIL(err, DEAP_EINVAL,
                     "option moduli: g_inf = %g: a fully relaxing material has "
                     "no long-term moduli; export the instantaneous ones",
                     c->g_inf);
  const double s = c->u->stress_per_Pa, scale = long_term ? c->g_inf : 1.0;
  c->C[0] = mat->C10 * s * scale;
  c->C[1] = mat->C20 * s * scale;
  c->C[2] = mat->C30 * s * scale;
  /* Yeoh: mu0 = 2 C10, K0 = 2 / D1 (Abaqus Analysis User's Guide, hyperelastic behaviour). */
  c->mu0 = 2 * mat->C10 * s;
  c->K0 = opt->bulk_ratio * c->mu0;
  c->D1 = 2 / c->K0;
  /* Long-term D1: the bulk modulus relaxes only when k_i = g_i. */
  if (long_term && opt->bulk == DEAP_FE_BULK_AS_SHEAR) c->D1 /= c->g_inf;
  /* every written number a normal double: a subnormal C10 makes D1 inf, a huge bulk_ratio makes
   * K0 inf and D1 0 (which Abaqus reads as incompressible, under a header saying "nearly") */
  if (fpclassify(c->mu0) != FP_NORMAL || fpclassify(c->K0) != FP_NORMAL ||
      fpclassify(c->D1) != FP_NORMAL)
    return DEAP_FAIL(err, DEAP_EINVAL,
                     "D1 = 2/K0 with K0 = bulk_ratio * 2 C10 = %g * %g %s is %g 1/%s: not a finite "
                     "positive number a reader can use (option bulk_ratio, or C10 = %g Pa)",
                     opt->bulk_ratio, c->mu0, c->u->stress_unit, c->D1, c->u->stress_unit, mat->C10);
  /* Abaqus (*VISCOELASTIC, PRONY) and Ansys (TB,PRONY) need sum g_i < 1 */
  if (mat->n_prony > 0 && !(c->g_inf > DEAP_FE_MIN_G_INF))
    return DEAP_FAIL(err, DEAP_EINVAL,
                     "the Prony moduli sum to %.12g (g_inf = %.3g): Abaqus and Ansys need the sum "
                     "below 1 (g_inf > %g), a material with some long-term stiffness; this set "
                     "relaxes fully and cannot be exported", 1 - c->g_inf, c->g_inf,
                     DEAP_FE_MIN_G_INF);
  c->density = isfinite(opt->density_kg_m3) && opt->density_kg_m3 > 0
                   ? opt->density_kg_m3 * c->u->density_per_kg_m3
                   : NAN;
  return DEAP_OK;
}

/* The constants the fit flagged as not identifiable (bits of mask, deap_material_n_params
 * order), named behind cm; nothing when none is. */
static void put_flagged(text_buf *b, const char *cm, const deap_material *mat,
                        unsigned long mask) {
  const size_t n = deap_material_n_params(mat);
  char names[256] = "";
  for (size_t i = 0; i < n && i < 8 * sizeof mask; i++) {
    if (!(mask >> i & 1)) continue;
    const size_t len = strlen(names);
    if (i < DEAP_YEOH_N)
      snprintf(names + len, sizeof names - len, "%sC%zu0", len ? ", " : "", i + 1);
    else
      snprintf(names + len, sizeof names - len, "%s%s_%zu", len ? ", " : "",
               (i - DEAP_YEOH_N) % 2 ? "tau" : "g", (i - DEAP_YEOH_N) / 2 + 1);
  }
  if (names[0])
    put(b, "%s NOT IDENTIFIABLE (flagged by the fit: the data do not determine them; do not "
           "trust the numbers):\n%s   %s.\n", cm, cm, names);
}

/* The header every format writes, each line behind the format's comment marker cm. */
static void put_header(text_buf *b, const char *cm, const deap_material *mat,
                       const deap_fe_options *opt, const fe_card *c) {
  put(b, "%s deapfit %s: Yeoh + Prony material%s%s\n", cm, deap_version(),
      opt->source ? " from " : "", opt->source ? opt->source : "");
  put(b, "%s units: %s (stress %s, time s, D1 1/%s%s%s)\n", cm, c->u->name, c->u->stress_unit,
      c->u->stress_unit, isfinite(c->density) ? ", density " : "",
      isfinite(c->density) ? c->u->density_unit : "");
  put(b,
      "%s D1 = 2/K0 with K0 = %g * mu0, mu0 = 2 C10 = " NUM " %s: nearly incompressible "
      "(Poisson's ratio %.5g).\n",
      cm, opt->bulk_ratio, c->mu0, c->u->stress_unit,
      (3 * opt->bulk_ratio - 2) / (2 * (3 * opt->bulk_ratio + 1)));
  put(b,
      "%s   deapfit's model is incompressible; D1 = 0 means incompressible to Abaqus/Standard "
      "(hybrid elements only)\n%s   and is replaced by a default by CalculiX (6.7 %% off in "
      "uniaxial tension at stretch 3 in mm-N-s).\n",
      cm, cm);
  put_flagged(b, cm, mat, opt->not_identifiable);
  if (mat->n_prony == 0) {
    put(b, "%s no Prony terms: purely hyperelastic, instantaneous = long-term constants.\n", cm);
    return;
  }
  put(b, "%s G(t) = g_inf + sum g_i exp(-t/tau_i), g_inf = " NUM "; tau in s.\n", cm, c->g_inf);
  put(b, "%s bulk: %s\n", cm,
      opt->bulk == DEAP_FE_BULK_AS_SHEAR
          ? "k_i = g_i (the bulk modulus relaxes like the shear modulus, "
            "as requested)"
          : "k_i = 0 (the bulk modulus does not relax: the fit is "
            "incompressible and says nothing about it)");
  if (mat->formulation == DEAP_FORM_QLV_CAUCHY) {
    put(b,
        "%s formulation: fitted with QLV on the Cauchy stress, what the FE code's finite-strain"
        " Prony model\n%s   integrates in homogeneous tests (docs/model.md section 2).\n",
        cm, cm);
  } else {
    put(b,
        "%s formulation: fitted with QLV on the NOMINAL stress. WARNING: the FE code relaxes "
        "the deviatoric\n%s   Kirchhoff stress (QLV on the Cauchy stress); the two agree for "
        "a step in stretch but differ by\n%s   13-58 %% of peak on ramps. Refit with the "
        "Cauchy formulation to reproduce the tests in the FE code.\n",
        cm, cm, cm);
  }
  put(b,
      "%s price of the Cauchy formulation (measured with an independent implementation on "
      "public VHB 4910 tests,\n%s   not re-measured by deapfit): twice the fit cost on three "
      "relaxation files, loading-unloading\n%s   predicted within 13-19 %% of peak against "
      "7-9 %% for the nominal QLV.\n",
      cm, cm, cm);
}

/* What CalculiX makes of the Abaqus card of a viscoelastic material (checked with CalculiX
 * 2.20, tests/test_export_ccx.c): it does not know MODULI= nor *VISCOELASTIC, warns, and runs
 * the hyperelastic constants as a purely elastic material, exit status 0. */
static void put_calculix(text_buf *b, const deap_material *mat, int long_term, const fe_card *c) {
  double tau_max = 0;
  for (int k = 0; k < mat->n_prony; k++) tau_max = fmax(tau_max, mat->tau[k]);
  put(b, "** CalculiX (2.20) reads this deck only in part: it ignores MODULI=%s and\n"
         "**   *VISCOELASTIC, TIME=PRONY (\"Card image cannot be interpreted\", warnings only) and "
         "exits 0 with a\n**   PURELY ELASTIC material of the constants below",
      long_term ? "LONG TERM" : "INSTANTANEOUS");
  if (long_term)
    put(b, " (long-term): right after t >> %.4g s,\n**   too soft at t = 0 by g_inf = %.4g "
           "(a stress 1/g_inf = %.4g times lower than this material's).\n",
        tau_max, c->g_inf, 1 / c->g_inf);
  else
    put(b, " (instantaneous): right at t = 0,\n**   too stiff at long times (t >> %.4g s) by "
           "1/g_inf = %.4g. Abaqus reads every card.\n",
        tau_max, 1 / c->g_inf);
}

static void put_abaqus(text_buf *b, const deap_material *mat, const deap_fe_options *opt,
                       const fe_card *c) {
  put_header(b, "**", mat, opt, c);
  const int visco = mat->n_prony > 0, long_term = opt->moduli == DEAP_FE_MODULI_LONG_TERM;
  if (!visco)
    put(b, "** C10, C20, C30: Yeoh constants (no MODULI parameter: without *VISCOELASTIC there "
           "is one set).\n");
  else if (long_term)
    put(b, "** C10, C20, C30: LONG-TERM Yeoh constants = g_inf * deapfit's instantaneous ones "
           "(Abaqus' default\n**   convention, MODULI=LONG TERM): Abaqus divides them by g_inf "
           "for t = 0.\n");
  else
    put(b,
        "** C10, C20, C30: INSTANTANEOUS Yeoh constants (t = 0), as deapfit fits them; "
        "MODULI=INSTANTANEOUS says so.\n**   Without it Abaqus reads them as long-term moduli "
        "and is 1/g_inf = %.4g times too stiff at t = 0.\n",
        1 / c->g_inf);
  if (visco) put_calculix(b, mat, long_term, c);
  put(b, "*MATERIAL, NAME=%s\n", opt->material_name);
  if (isfinite(c->density)) put(b, "*DENSITY\n" NUM ",\n", c->density);
  put(b, "*HYPERELASTIC, YEOH%s\n",
      visco ? (long_term ? ", MODULI=LONG TERM" : ", MODULI=INSTANTANEOUS") : "");
  put(b, "** C10, C20, C30, D1, D2, D3\n");
  put(b, NUM ", " NUM ", " NUM ", " NUM ", 0, 0\n", c->C[0], c->C[1], c->C[2], c->D1);
  if (!visco) return;
  put(b, "*VISCOELASTIC, TIME=PRONY\n** g_i, k_i, tau_i [s]\n");
  for (int k = 0; k < mat->n_prony; k++)
    put(b, NUM ", " NUM ", " NUM "\n", mat->g[k],
        opt->bulk == DEAP_FE_BULK_AS_SHEAR ? mat->g[k] : 0.0, mat->tau[k]);
}

/* TBDATA lines of n values, six per command (APDL's limit). */
static void put_tbdata(text_buf *b, const double *v, int n) {
  for (int i = 0; i < n; i += 6) {
    put(b, "TBDATA,%d", i + 1);
    for (int j = i; j < n && j < i + 6; j++) put(b, "," NUM, v[j]);
    put(b, "\n");
  }
}

static void put_ansys(text_buf *b, const deap_material *mat, const deap_fe_options *opt,
                      const fe_card *c) {
  put_header(b, "!", mat, opt, c);
  const int id = opt->material_id;
  put(b,
      "! material %s = MAT %d. C10, C20, C30: INSTANTANEOUS Yeoh constants (t = 0), as deapfit "
      "fits them:\n!   Ansys reads TB,HYPER beside TB,PRONY as the instantaneous response "
      "(as we read the Material\n!   Reference; not checked against it here).\n",
      opt->material_name, id);
  if (isfinite(c->density)) put(b, "MP,DENS,%d," NUM "\n", id, c->density);
  put(b, "TB,HYPER,%d,1,3,YEOH\n! C10, C20, C30, D1, D2, D3\n", id);
  const double hyper[6] = {c->C[0], c->C[1], c->C[2], c->D1, 0, 0};
  put_tbdata(b, hyper, 6);
  if (mat->n_prony == 0) return;
  double v[2 * DEAP_MAX_PRONY];
  for (int k = 0; k < mat->n_prony; k++) {
    v[2 * k] = mat->g[k];
    v[2 * k + 1] = mat->tau[k];
  }
  put(b, "! relative moduli alpha_i = g_i, relaxation times tau_i [s]\n");
  put(b, "TB,PRONY,%d,1,%d,SHEAR\n", id, mat->n_prony);
  put_tbdata(b, v, 2 * mat->n_prony);
  if (opt->bulk == DEAP_FE_BULK_AS_SHEAR) {
    put(b, "TB,PRONY,%d,1,%d,BULK\n", id, mat->n_prony);
    put_tbdata(b, v, 2 * mat->n_prony);
  }
}

int deap_fe_export(const deap_material *mat, const deap_fe_options *opt, char **text,
                   deap_error *err) {
  if (!mat || !opt || !text) return DEAP_FAIL(err, DEAP_EINVAL, "NULL argument");
  *text = NULL;
  fe_card c = {0};
  int rc = make_card(mat, opt, &c, err);
  if (rc) return rc;
  text_buf b = {0};
  if (opt->format == DEAP_FE_ABAQUS) put_abaqus(&b, mat, opt, &c);
  else put_ansys(&b, mat, opt, &c);
  if (b.failed || !b.s) {
    free(b.s);
    return DEAP_FAIL(err, DEAP_ENOMEM, "out of memory writing the FE cards");
  }
  *text = b.s;
  return DEAP_OK;
}
