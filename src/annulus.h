/* Private: the axisymmetric frame of the paper's experiment (model.md section 3, "Active area
 * inside a passive frame"). A circular electrode disk 0 <= R <= A, uniformly equibiaxial at
 * l = r(A)/A, inside a passive annulus A <= R <= B of the same film (reference thickness H0),
 * whose outer edge is held at r(B) = lo B. In the annulus lr = dr/dR, lt = r/R, l3 = 1/(lr lt),
 * I1 = lr^2 + lt^2 + l3^2, nominal stresses s_r = 2 W'(I1)(lr - l3^2/lr), s_t = 2 W'(I1)(lt -
 * l3^2/lt), each with its own QLV history (internal variables at every quadrature point),
 * equilibrium d(R s_r)/dR = s_t, traction s_r(A) = P_biax(l) - e0 er V^2 l^3 / H0^2.
 *
 * Discretisation: linear elements in r(R) on a mesh uniform in log R, two Gauss points per
 * element, the weak form (virtual work) solved by Newton with the analytic (tridiagonal) tangent.
 * Unknowns: the nodal radii r_0 = A l, ..., r_{N-1}; r_N = lo B is imposed. Time: the QLV
 * recursion of model.md section 2 at every point (exact for elastic stresses linear in time over a
 * step), so a step is a nonlinear solve at the new voltage and outer stretch.
 *
 * Energies are those of the whole film (disk + annulus), J, with the convention of src/sim.c:
 * elastic = stored energy of the elastic branch, branch work = work into the Prony branches
 * (dissipated plus what they hold), electrostatic work = the work of the electrostatic forces on
 * the film, int 1/2 V^2 dC (the negative of the energy converted to the electrical side). */
#ifndef DEAP_ANNULUS_H
#define DEAP_ANNULUS_H

#include "deapfit/error.h"
#include "deapfit/model.h"

/* The film's law after the fidelity plan's folding (as in sim_model), for both regions and, in
 * the annulus, for each in-plane direction i (r, t) with its own internal variables:
 *   S_i = s_el D_i + P_off + sum_k h_k,i,  dh_k,i/dt = -h_k,i/tau_k + g_k dD_i/dt,
 * the driver D_i the formulation's (deap__qlv_driver): the nominal elastic stress Pe_i (nominal)
 * or the Cauchy one l_i Pe_i (cauchy, model.md section 2 per direction of the membrane), and the
 * nominal stress s_i = S_i (nominal) or S_i / l_i (cauchy); P_off is then a relaxed Cauchy
 * stress. At l_r = l_t = l this is the equibiaxial film's law of src/qlv.c. */
typedef struct deap__annulus_law {
  double C[DEAP_YEOH_N]; /* instantaneous Yeoh constants, Pa */
  double s_el;           /* multiplier of the instantaneous elastic stress */
  double P_off;          /* constant nominal stress (folded frozen terms), Pa */
  int nk;                /* Prony terms integrated */
  double g[DEAP_MAX_PRONY], tau[DEAP_MAX_PRONY]; /* -, s */
  deap_formulation form; /* what the Prony series relaxes (0: nominal) */
} deap__annulus_law;

/* Geometry, reference configuration. */
typedef struct deap__annulus_geom {
  double A, B;          /* electrode and outer radius, m, B >= A > 0 (B == A: no annulus) */
  double H0;            /* thickness, m */
  double eps;           /* e0 er, F/m */
  double stretch0;      /* uniform stretch of the initial (relaxed, h = 0) state, and of r(B)/B */
  double passive_scale; /* multiplier of the annulus's Yeoh constants (1: same film) */
  int n_elements;       /* elements of the annulus (0: deap__ANNULUS_ELEMENTS) */
} deap__annulus_geom;

/* Default mesh: converged to < 1e-4 on the capacitance (tests/test_annulus.c). */
enum { deap__ANNULUS_ELEMENTS = 32 };

typedef struct deap__annulus deap__annulus;

/* What a state holds (all at the current, committed time). */
typedef struct deap__annulus_out {
  double stretch;          /* electrode l = r(A)/A */
  double capacitance_F;    /* e0 er pi A^2 l^4 / H0 */
  double voltage_V;        /* electrode voltage */
  double outer_stretch;    /* r(B)/B */
  double elastic_J;        /* stored energy of the elastic branch (absolute) */
  double branch_work_J;    /* cumulative work into the Prony branches since creation */
  double passive_elastic_J;     /* the annulus's part of elastic_J */
  double passive_branch_work_J; /* the annulus's part of branch_work_J */
  double boundary_work_J;  /* cumulative work of the outer-edge force since creation */
  double es_work_J;        /* cumulative work of the electrostatic forces since creation */
  double electrode_stress_Pa; /* nominal stress of the electrode P (elastic QLV part) */
  double electrode_pe_Pa;  /* the driver of its recursion: Pe(l) (nominal) or l Pe(l) (cauchy) */
  double traction_Pa;      /* pull of the annulus on the electrode edge (nominal, Pa): the
                              annulus's part of the virtual work at r(A), -f_0 / A */
  double outer_traction_Pa; /* nominal radial stress the frame exerts at R = B (reaction) */
  double min_passive_stress_Pa; /* min over the annulus's points of min(lr s_r, lt s_t): the
                                   smallest in-plane Cauchy stress, Pa (< 0: compression) */
  double min_passive_radius_m;  /* reference radius R of that point, m */
  int min_passive_dir;          /* its direction: 0 radial, 1 hoop */
  double sup_pe_change_Pa; /* max over points of |Pe - Pe(stretch0)| (either direction) */
  double sup_pe_step_Pa;   /* max over points of |Pe(now) - Pe(previous step)| */
} deap__annulus_out;

/* Create the relaxed uniform state at stretch0 (h = 0, V = 0). *out owned by the caller
 * (deap__annulus_free). Returns 0, DEAP_EINVAL for a bad geometry or law, DEAP_ENOMEM. */
int deap__annulus_create(const deap__annulus_law *law, const deap__annulus_geom *geom,
                         deap__annulus **out, deap_error *err);
void deap__annulus_free(deap__annulus *a);

/* A copy of src (*out owned by the caller), and the copy of src's state into dst, a clone of it
 * (same law and mesh): to evaluate a step's path from the state before it. */
int deap__annulus_clone(const deap__annulus *src, deap__annulus **out, deap_error *err);
void deap__annulus_assign(deap__annulus *dst, const deap__annulus *src);

/* Advance by dt >= 0 s (dt = 0: an instantaneous jump, h_k take g_k dPe) to electrode voltage V
 * and outer stretch lo, solving the quasi-static equilibrium; the works over the step use the
 * trapezoid rule (voltage squared and forces linear over the step). On failure the state is left
 * unchanged and DEAP_EUNSTABLE (no equilibrium near the last one: pull-in, or an annulus that
 * would fold) or DEAP_ENOCONV is returned. */
int deap__annulus_step(deap__annulus *a, double dt, double V, double lo, deap_error *err);

/* The same step at a fixed electrode charge Q (C; the voltage is Q / C(l)). */
int deap__annulus_step_charge(deap__annulus *a, double dt, double Q, double lo, deap_error *err);

/* The same step with the electrode stretch imposed (r(A) = A l): the annulus alone is in
 * equilibrium, the electrode's own balance is left to the caller (a lumped-mass electrode). */
int deap__annulus_step_interface(deap__annulus *a, double dt, double l, double V, double lo,
                                 deap_error *err);

/* The cycle map's periodic solve (src/sim_cycles.c) on the internal variables of each Prony term
 * k (the electrode's and every point's radial and hoop ones): h = w_end[k] h(end) + w_start[k]
 * h(start), written into end; start is a state of the same annulus (a clone; may be end). */
void deap__annulus_combine_terms(deap__annulus *end, const deap__annulus *start,
                                 const double *w_end, const double *w_start);

/* max |h(a) - h(b)| over the internal variables of term k of two states of the same annulus, Pa. */
double deap__annulus_term_change(const deap__annulus *a, const deap__annulus *b, int k);

/* max |h| over the internal variables of term k, Pa. */
double deap__annulus_term_size(const deap__annulus *a, int k);

/* The committed state. */
void deap__annulus_get(const deap__annulus *a, deap__annulus_out *out);

/* Interface stiffness -dT/dl of the annulus alone (T its pull on the electrode, nominal, Pa) at
 * the committed state with the elastic tangent multiplied by k_el (s_el: long-term law; s_el +
 * sum g_k: instantaneous): the Schur complement of the tangent on r(A), times A. Pa. */
double deap__annulus_interface_stiffness(const deap__annulus *a, double k_el);

/* Pull T(l) of the annulus alone on the electrode (nominal, Pa) and dT/dl at electrode stretch l
 * and outer stretch lo: history 0 with the law's elastic branch only (an equilibrium curve),
 * history 1 a trial step of dt s from the committed state (a lumped-mass electrode's force).
 * Warm-started from the committed state, which it leaves unchanged. Returns 0 or
 * DEAP_EUNSTABLE / DEAP_ENOCONV. */
int deap__annulus_pull(const deap__annulus *a, double dt, int history, double l, double lo,
                       double *T, double *dT, deap_error *err);

/* An outward load on the electrode edge (nominal, Pa: force / (edge length x H0)) for the next
 * steps; 0 by default. Its work is the caller's. */
void deap__annulus_set_load(deap__annulus *a, double T_ext);

/* The residual f (Pa m, per 2 pi H0; n = n_elements + 1 values) and its tridiagonal tangent
 * df/dr (diagonal dg, n values; upper = lower diagonal of, n - 1 values) at the trial nodal radii
 * r, for a step of dt s from the committed state under its last drive; electrode != 0 adds the
 * electrode's equation to f[0]. For tests of the tangent; the state is unchanged. Returns 0 or
 * DEAP_EINVAL outside the domain (a folded point). */
int deap__annulus_residual(const deap__annulus *a, double dt, int electrode, const double *r,
                           double *f, double *dg, double *of);

/* Nodal radii of the committed state (n = n_elements + 1 values, m) and reference radii. */
int deap__annulus_nodes(const deap__annulus *a, const double **R, const double **r);

#endif
