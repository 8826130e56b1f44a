/* deapfit: a material's constants as finite-element input cards (Abaqus keyword format, which
 * CalculiX reads only in part, and Ansys APDL), with the moduli convention, the compressibility,
 * the units, what CalculiX ignores and the constants the fit could not identify written on the
 * card, so that the numbers cannot be pasted in the wrong convention.
 * Conventions: docs/model.md section 2 (FE-consistent variant) and docs/fe_export.md. */
#ifndef DEAPFIT_FE_EXPORT_H
#define DEAPFIT_FE_EXPORT_H

#include "deapfit/error.h"
#include "deapfit/export.h"
#include "deapfit/model.h"

#ifdef __cplusplus
extern "C" {
#endif

/* Target input format. */
typedef enum deap_fe_format {
  DEAP_FE_ABAQUS = 0, /* *MATERIAL / *HYPERELASTIC, YEOH / *VISCOELASTIC, TIME=PRONY (also read
                         by CalculiX, which ignores the viscoelastic card) */
  DEAP_FE_ANSYS = 1   /* MP / TB,HYPER,..,YEOH / TB,PRONY,..,SHEAR (APDL) */
} deap_fe_format;

/* Consistent unit system of the written numbers. Time is in s in all three. mm-N-s and
 * mm-tonne-s are the same system (1 N = 1 tonne mm/s^2): stress in MPa, density in tonne/mm^3. */
typedef enum deap_fe_units {
  DEAP_FE_UNITS_SI = 0,        /* Pa, kg/m^3, s */
  DEAP_FE_UNITS_MM_N_S = 1,    /* MPa (N/mm^2), tonne/mm^3, s */
  DEAP_FE_UNITS_MM_TONNE_S = 2 /* MPa, tonne/mm^3, s */
} deap_fe_units;

/* Which hyperelastic constants are written. */
typedef enum deap_fe_moduli {
  DEAP_FE_MODULI_INSTANTANEOUS = 0, /* deapfit's own (instantaneous) constants; Abaqus gets
                                       MODULI=INSTANTANEOUS when there are Prony terms */
  DEAP_FE_MODULI_LONG_TERM = 1      /* g_inf * the instantaneous constants (Abaqus' default
                                       convention); refused when g_inf = 0 */
} deap_fe_moduli;

/* Volumetric relaxation. */
typedef enum deap_fe_bulk {
  DEAP_FE_BULK_ELASTIC = 0, /* k_i = 0: the bulk modulus does not relax (an incompressible fit
                               says nothing about it) */
  DEAP_FE_BULK_AS_SHEAR = 1 /* k_i = g_i: the bulk modulus relaxes like the shear modulus */
} deap_fe_bulk;

/* Export options; start from deap_fe_default_options(). */
typedef struct deap_fe_options {
  deap_fe_format format;     /* default DEAP_FE_ABAQUS */
  deap_fe_units units;       /* default DEAP_FE_UNITS_SI */
  deap_fe_moduli moduli;     /* default DEAP_FE_MODULI_INSTANTANEOUS */
  deap_fe_bulk bulk;         /* default DEAP_FE_BULK_ELASTIC */
  double bulk_ratio;         /* K0 / mu0 at t = 0 (> 1), which sets D1 = 2 / K0 with
                                mu0 = 2 C10: default 1000 (Poisson's ratio 0.4995) */
  double density_kg_m3;      /* written as *DENSITY / MP,DENS when finite and > 0; default NAN */
  const char *material_name; /* letters, digits, '_' or '-', starting with a letter, at most 64
                                characters; default "DEAPFIT" */
  const char *source;        /* named in the header comment (e.g. the parameter file); may be
                                NULL */
  int material_id;           /* Ansys material number (MAT, TB, MP), >= 1; default 1;
                                the Abaqus card names the material instead */
  unsigned long not_identifiable; /* bit i set: the fit flagged material parameter i (C10, C20,
                                C30, g_1, tau_1, ... as deap_material_n_params orders them) as
                                not identifiable: the card names them in a comment; default 0 */
} deap_fe_options;

/* The default options. */
DEAP_API deap_fe_options deap_fe_default_options(void);

/* Format / unit system from its name ("abaqus", "ansys"; "SI", "mm-N-s", "mm-tonne-s", case-
 * insensitive). Return 0 or DEAP_EINVAL. */
DEAP_API int deap_fe_format_parse(const char *name, deap_fe_format *format);
DEAP_API int deap_fe_units_parse(const char *name, deap_fe_units *units);

/* The input cards of mat in the options' format, as a NUL-terminated text (caller frees with
 * free()). Refuses (DEAP_EINVAL, message in err) a material without positive finite C10, with
 * non-finite constants or an invalid Prony series, Prony moduli summing to 1 (g_inf <= 1e-9:
 * the FE codes need sum g_i < 1), long-term moduli with g_inf = 0, a bulk_ratio <= 1, a C10 or
 * bulk_ratio that makes K0 or D1 zero, subnormal or infinite, an invalid material name, a
 * material_id < 1. DEAP_ENOMEM when out of memory. */
DEAP_API int deap_fe_export(const deap_material *mat, const deap_fe_options *opt, char **text,
                            deap_error *err);

/* The warning a user must see when exporting mat, or NULL: a set fitted with the nominal-stress
 * QLV (which FE codes do not integrate) that has Prony terms. Constant text; do not free. */
DEAP_API const char *deap_fe_formulation_warning(const deap_material *mat);

#ifdef __cplusplus
}
#endif
#endif
