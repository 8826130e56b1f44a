/* deapfit: the material model. Incompressible Yeoh hyperelasticity in the three homogeneous test
 * modes, and quasi-linear viscoelasticity (Prony series) over a stretch history.
 * Equations: docs/model.md sections 1-2 (installed in share/doc/deapfit). All quantities SI
 * (Pa, s). */
#ifndef DEAPFIT_MODEL_H
#define DEAPFIT_MODEL_H

#include "deapfit/export.h"
#include <stddef.h>

#ifdef __cplusplus
extern "C" {
#endif

/* Homogeneous deformation modes. */
typedef enum deap_mode {
  DEAP_MODE_UNIAXIAL = 0,    /* (l, l^-1/2, l^-1/2) */
  DEAP_MODE_EQUIBIAXIAL = 1, /* (l, l, l^-2) */
  DEAP_MODE_PURE_SHEAR = 2   /* (l, 1, 1/l), planar tension */
} deap_mode;
#define DEAP_N_MODES 3

/* Kinematics of one mode as a descriptor: nominal stress P = factor(l) * W'(I1(l)). */
typedef struct deap_mode_desc {
  const char *name;                 /* "uniaxial", "equibiaxial", "pure-shear" */
  double (*I1)(double stretch);     /* first invariant */
  double (*dI1)(double stretch);    /* dI1/dl */
  double (*factor)(double stretch); /* P / W' */
  double (*dfactor)(double stretch);
} deap_mode_desc;

/* Descriptor of a mode; NULL for an invalid value. */
DEAP_API const deap_mode_desc *deap_mode_get(deap_mode mode);
/* Mode from its name (case-insensitive, also "planar", "biaxial"); returns 0 or DEAP_EINVAL. */
DEAP_API int deap_mode_parse(const char *name, deap_mode *mode);

#define DEAP_YEOH_N 3 /* C10, C20, C30 */

/* Yeoh nominal (1st Piola-Kirchhoff) stress in Pa at stretch l; C = {C10, C20, C30} in Pa.
 * If dC is not NULL it receives dP/dC_i (linear in C, so these are the regression basis).
 * If dl is not NULL it receives dP/dl. */
DEAP_API double deap_yeoh_stress(deap_mode mode, const double C[DEAP_YEOH_N], double stretch,
                                 double dC[DEAP_YEOH_N], double *dl);

/* The regression basis of n stretches at once, as three arrays: P = C10 b0 + C20 b1 + C30 b2
 * with b0 = f(l), b1 = 2 f (I1 - 3), b2 = 3 f (I1 - 3)^2 (what deap_yeoh_stress returns in dC).
 * The four arrays must not overlap. Returns DEAP_EINVAL for an invalid mode or NULL arrays with
 * n > 0, else 0. */
DEAP_API int deap_yeoh_basis(deap_mode mode, const double *stretch, size_t n, double *b0,
                             double *b1, double *b2);

/* Yeoh strain energy per reference volume W(I1) in J/m^3. */
DEAP_API double deap_yeoh_energy(const double C[DEAP_YEOH_N], double I1);

/* Drucker tangent of a mode: d(Kirchhoff stress)/d(log stretch) in Pa, with the Kirchhoff stress
 * tau = l * (Cauchy) / l ... taken as tau = l * P (incompressible, the loading direction). Stable
 * where positive. */
DEAP_API double deap_drucker_tangent(deap_mode mode, const double C[DEAP_YEOH_N], double stretch);

/* deap_drucker_tangent at n stretches at once (out[i] for stretch[i]); DEAP_EINVAL for an
 * invalid mode or NULL arrays with n > 0. */
DEAP_API int deap_drucker_tangents(deap_mode mode, const double C[DEAP_YEOH_N],
                                   const double *stretch, size_t n, double *out);

#define DEAP_MAX_PRONY 8

/* Which stress the Prony series relaxes (model.md section 2). */
typedef enum deap_formulation {
  DEAP_FORM_QLV_NOMINAL = 0, /* QLV on the nominal stress (default; deapfit's fits so far) */
  DEAP_FORM_QLV_CAUCHY = 1   /* QLV on the Cauchy stress: the FE codes' finite-strain Prony
                                model (Abaqus) in homogeneous coaxial tests */
} deap_formulation;

/* What a film does where the model would put it in compression (a thin specimen buckles: it
 * carries no compressive load). */
typedef enum deap_slack {
  DEAP_SLACK_NONE = 0, /* no slack: the model's stress as computed, compression included */
  DEAP_SLACK_CUT = 1,  /* the stress is cut at 0; the internal variables follow the grip */
  DEAP_SLACK_FILM = 2  /* while slack the film has its own stretch, the one at which its stress
                          is 0 (longer than the grip's), and the internal variables follow it
                          until the grip takes the film up again */
} deap_slack;

/* Name of a slack model ("none", "cut", "film"); NULL for an invalid value. */
DEAP_API const char *deap_slack_name(deap_slack slack);
/* Slack model from its name; returns 0 or DEAP_EINVAL. */
DEAP_API int deap_slack_parse(const char *name, deap_slack *slack);
/* Name of a formulation ("nominal", "cauchy"); NULL for an invalid value. */
DEAP_API const char *deap_formulation_name(deap_formulation form);
/* Formulation from its name; returns 0 or DEAP_EINVAL. */
DEAP_API int deap_formulation_parse(const char *name, deap_formulation *form);

/* A material: instantaneous Yeoh constants and a normalised Prony relaxation function
 * G(t) = g_inf + sum_k g_k exp(-t / tau_k), g_inf = 1 - sum_k g_k. */
typedef struct deap_material {
  double C10, C20, C30;        /* Pa, instantaneous */
  int n_prony;                 /* 0 .. DEAP_MAX_PRONY; 0 = purely hyperelastic */
  double g[DEAP_MAX_PRONY];    /* -, each >= 0, sum <= 1 */
  double tau[DEAP_MAX_PRONY];  /* s, > 0 */
  deap_formulation formulation; /* what the Prony series relaxes; zero = nominal (default) */
  deap_slack slack;             /* compression of a film (deap_qlv_stress); zero = none */
  double loss_factor;           /* tan delta above the relaxation window (a frequency test; the
                                   simulator's damping of a ringing film); 0 = not given */
} deap_material;

/* g_inf = 1 - sum g_k. */
DEAP_API double deap_material_g_inf(const deap_material *mat);

/* Number of physical parameters of a material: 3 + 2 * n_prony, ordered
 * C10, C20, C30, g_1, tau_1, g_2, tau_2, ... */
DEAP_API size_t deap_material_n_params(const deap_material *mat);

/* QLV nominal stress over a sampled history (model.md section 2, recursive internal variables,
 * exact for the relaxed stress linear in time over each step). mat->formulation chooses what
 * the Prony series relaxes: the nominal stress Pe, or the Cauchy stress sigma_e = l Pe with
 * P = sigma / l (identical for a step in stretch). mat->slack chooses what happens where the
 * stress would be compressive (deap_slack); with DEAP_SLACK_FILM the film's stress is 0 while
 * slack and the Jacobian is exact wherever the slack state of each row does not change under a
 * small change of the parameters (it is not differentiable at the switching points). time[n] strictly increasing (s), stretch[n];
 * the history starts unstretched and stress-free, with stretch[0] applied as an instantaneous jump
 * at time[0] (h_k(0) = g_k Pe(0), so stress[0] = Pe(0); identical to "at rest" when
 * stretch[0] = 1). stress[n] out (Pa). If jac is not NULL it receives the
 * n x deap_material_n_params(mat) row-major Jacobian dP/dparam in the order above (exact forward
 * sensitivities). Returns 0, or DEAP_EINVAL for NULL arrays, n == 0, an invalid mode or n_prony,
 * non-increasing time or a non-positive tau (outputs then undefined). */
DEAP_API int deap_qlv_stress(const deap_material *mat, deap_mode mode, const double *time,
                             const double *stretch, size_t n, double *stress, double *jac);

/* Ideal step response P(t) = stress_instantaneous * G(t) (Pa), step at t = 0, time[n] >= 0 strictly
 * increasing (s); the material's Yeoh constants are unused. If jac is not NULL it receives the
 * n x (1 + 2 n_prony) row-major Jacobian ordered stress_instantaneous, g_1, tau_1, g_2, ...
 * Returns 0, or DEAP_EINVAL for NULL arrays, n == 0, time[0] < 0, non-increasing time, bad tau. */
DEAP_API int deap_qlv_step_stress(const deap_material *mat, double stress_instantaneous,
                                  const double *time, size_t n, double *stress, double *jac);

#ifdef __cplusplus
}
#endif
#endif
