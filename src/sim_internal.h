/* Private: the simulator's reduced model, the cycle phases and the statistics the fidelity
 * analysis needs (src/sim.c, src/fidelity.c, src/sweep.c). */
#ifndef DEAP_SIM_INTERNAL_H
#define DEAP_SIM_INTERNAL_H

#include "deapfit/sim.h"

/* What the fidelity plan keeps. */
typedef struct sim_plan {
  int inertia;                      /* 1: equation of motion; 0: quasi-static */
  int prony_action[DEAP_MAX_PRONY]; /* PRONY_KEEP, PRONY_RELAXED, PRONY_FROZEN */
  int leakage;                      /* 1: film leakage modelled */
  int gravity;                      /* 1: weight of the moving mass applied */
} sim_plan;

enum { PRONY_KEEP = 0, PRONY_RELAXED = 1, PRONY_FROZEN = 2 };

/* The model one run integrates: geometry, folded material, circuit. */
typedef struct sim_model {
  double L0, H0, V0;       /* reference side, thickness (m), volume (m^3) */
  double eps;              /* e0 er, F/m */
  double M;                /* m L0, the inertia of the edge equation (kg m) */
  double mass;             /* m, kg */
  double lp, lmax;         /* pre-stretch; lmax (mechanical actuation) */
  double C[DEAP_YEOH_N];   /* instantaneous Yeoh constants, Pa */
  double s_el;             /* multiplier of Pe in the elastic branch: g_inf + folded frozen g_k */
  double P_off;            /* constant stress of folded frozen terms: -sum g_k Pe(lp), Pa */
  int nk;                  /* kept Prony terms */
  double g[DEAP_MAX_PRONY], tau[DEAP_MAX_PRONY];
  int frame;               /* passive frame present */
  double r;                /* active / total area */
  deap_cycle_kind cycle;
  deap_actuation actuation;
  deap_boundary boundary;
  double Vh, Vact;         /* harvesting and actuation voltage, V */
  double Rp;               /* constant film resistance (INFINITY = none) */
  double rho_e;            /* resistivity (INFINITY = use Rp) */
  double Re;               /* series resistance */
  double F_grav;           /* m g, N (0 when gravity dropped) */
  double T[3];             /* phase durations, s */
} sim_model;

/* Statistics of a run that the error bounds need (over the reported cycle). */
typedef struct sim_stats {
  double sup_rate_Pe;      /* sup |dPe/dt| of the active film (and frame), Pa/s */
  double sup_dPe;          /* sup |Pe(l) - Pe(lp)| (active and frame), Pa */
  double sup_acc;          /* sup |d2l/dt2|, 1/s^2 */
  double tv_stretch;       /* total variation of l over the cycle */
  double sens_conv;        /* sup over force-controlled samples of (V^2/2) C'(l) / K_relaxed, m */
  double time_on;          /* time under voltage, s */
  double fes_max;          /* sup of the electrostatic edge force, N */
  double ring_J;           /* quasi-static jumps at voltage steps under force control: sum of
                              2 |dl| (V^2/2) C'(l), the conversion an undamped ringing of that
                              amplitude could change (J) */
} sim_stats;

/* Build the model of a plan (plan NULL: keep everything). */
void deap__sim_model(const deap_material *mat, const deap_scene *scene, const sim_plan *plan,
                     sim_model *m);

/* Run one simulation of a model; fills result (cycle + limits) and stats. */
int deap__sim_run(const sim_model *m, const deap_material *mat, const deap_scene *scene,
                  const deap_sim_options *o, int quasi_static, deap_sim_result *res,
                  sim_stats *stats, deap_error *err);

/* The plan for a scene (time-scale rules of model.md section 4). */
void deap__fidelity_plan(const deap_material *mat, const deap_scene *scene,
                         const deap_sim_options *o, sim_plan *plan);

/* Fill result->items/error_bound_J/work_error_bound_J from the plan and the run statistics.
 * Returns the number of items whose bound exceeds fidelity_tol * |energy_converted| and that
 * were reduced (the caller then keeps them and runs again). The items to keep are marked in
 * upgrade (same layout as the plan). */
int deap__fidelity_bounds(const deap_material *mat, const deap_scene *scene,
                          const deap_sim_options *o, const sim_plan *plan, const sim_model *m,
                          const sim_stats *st, deap_sim_result *res, sim_plan *upgrade);

/* Elastic edge stiffness of the active film at stretch l (no voltage), N per unit stretch, with
 * the instantaneous response (all terms unrelaxed). */
double deap__sim_stiffness_instant(const deap_material *mat, const deap_scene *scene, double l);

#endif
