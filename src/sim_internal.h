/* Private: the simulator's reduced model, the cycle phases, the instant evaluation shared by the
 * quasi-static stepper (src/sim_qs.c), the ODE driver (src/sim_ode.c) and the limits
 * (src/sim_limits.c), and the statistics the fidelity analysis needs (src/fidelity.c). The run
 * itself is src/sim.c. */
#ifndef DEAP_SIM_INTERNAL_H
#define DEAP_SIM_INTERNAL_H

#include "annulus.h"
#include "deapfit/sim.h"
#include "sim_result_internal.h"
#include "qlv_internal.h"

#include <gsl/gsl_roots.h>
#include <math.h>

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
  double P_off;            /* constant relaxed stress of folded frozen terms: -sum g_k D(lp), Pa,
                              with D the formulation's driver (deap__sim_drv) */
  deap_formulation form;   /* what the Prony series relaxes (the material's) */
  deap_slack slack;        /* the active film's compression model (the material's) */
  int nk;                  /* kept Prony terms */
  double g[DEAP_MAX_PRONY], tau[DEAP_MAX_PRONY];
  int frame;               /* passive frame present: the annulus of src/annulus.c */
  double r;                /* active / window area at pre-stretch */
  int frame_elements;      /* elements of the annulus (0: its default) */
  deap_cycle_kind cycle;
  deap_actuation actuation;
  deap_boundary boundary;
  double Vh, Vact;         /* harvesting and actuation voltage, V */
  double Rp;               /* constant film resistance (INFINITY = none) */
  double rho_e;            /* resistivity (INFINITY = use Rp) */
  double Re;               /* series resistance */
  double F_grav;           /* m g, N (0 when gravity dropped) */
  double T[3];             /* phase durations, s */
  int sine;                /* prescribed sine stretch over the whole cycle (scene waveform) */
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
  /* Quasi-static jumps at voltage steps under force control, one slot per phase: the conversion
   * (V^2/2) C'(l) |dl| that a ringing of the jump amplitude |dl| about the new equilibrium could
   * change at the phase's own voltage V, and the time the phase has left to damp it (s). */
  double jump_conv_J[3];
  double jump_time_s[3];
  /* The active film's compression (reported cycle): samples where its stress was cut at zero
   * (slack), the lowest stretch of those, and the most compressive nominal stress it carried
   * with the slack model "none" (0 when it stayed in tension), Pa. */
  long slack_samples;
  double slack_stretch_min;
  double compression_min_Pa;
  /* The frame's annulus (no slack model: it keeps its compression): its most compressive
   * in-plane Cauchy stress over the reported cycle (0 when it stayed in tension), Pa, the
   * reference radius (m) and direction (0 radial, 1 hoop) of that point, and the time (s). */
  double frame_compression_Pa, frame_compression_R_m, frame_compression_t_s;
  int frame_compression_dir;
  int over_budget;         /* 1: the ODE stopped at the options' dynamic_step_budget */
  double stretch_time_integral; /* int l dt over the reported cycle, s (its mean stretch) */
} sim_stats;

/* ---------- the cycle: phases, ledger slots, state layout ---------- */

enum { MECH_POSITION = 0, MECH_FORCE = 1 };
enum { ELEC_OFF = 0, ELEC_VOLTAGE = 1, ELEC_CHARGE = 2 };

/* Slots of the energy ledger (quadratures carried at the end of the state vector), J. */
typedef enum sim_ledger {
  LEDGER_WORK_IN = 0,    /* work of the load (agent and weight) on the film */
  LEDGER_CONVERTED = 1,  /* mechanical -> electrical in the active phase */
  LEDGER_ACTUATION = 2,  /* conversion in the other phases (electrical actuation) */
  LEDGER_DISSIPATED = 3, /* work into the viscous (Prony) branches */
  LEDGER_LEAKAGE = 4,    /* int V^2 / Rp dt */
  LEDGER_SERIES = 5,     /* int Re I^2 dt */
  LEDGER_SNAP = 6,       /* work of the out-of-balance force across quasi-static jumps (the
                            kinetic energy an undamped film would have to lose), J */
  LEDGER_N = 7
} sim_ledger;

/* State layout of the ODE (and of the quasi-static stepper): l, dl/dt, the internal variables
 * of the active film (and of the frame), the charge, the ledger. */
enum { Y_L = 0, Y_V = 1, Y_H = 2 };
#define MAX_STATE (2 + 2 * DEAP_MAX_PRONY + 1 + LEDGER_N)

typedef struct phase {
  int role;          /* 0 stretch, 1 active, 2 return */
  int mech;          /* MECH_POSITION, MECH_FORCE */
  double l0, l1;     /* position ramp */
  double F0, F1;     /* agent force ramp, N (weight excluded) */
  int elec;          /* ELEC_* */
  double V0, V1;     /* source voltage ramp (ELEC_VOLTAGE) */
  double T;          /* duration, s */
  double t0;         /* start time in the cycle */
} phase;

/* Everything at one instant: forces, rates, electrical state. */
typedef struct inst {
  double l, v, a;       /* stretch, rate, acceleration */
  double V, q, Cf;      /* film voltage, charge, capacitance */
  double P;             /* active nominal stress (0 while the film is slack) */
  double P_taut;        /* the same before the slack cut (< 0 where the film would compress) */
  double Pp;            /* frame: smallest in-plane Cauchy stress of the annulus (tension), Pa */
  double Pp_R;          /* ... the reference radius of that point, m */
  int Pp_dir;           /* ... and its direction: 0 radial, 1 hoop */
  double Fel, Ffr, Fes, Fag, Fext; /* forces; Fext = agent + weight */
  double I;             /* source current (voltage mode) */
  double dpe;           /* D'(l) */
  double pe;            /* the driver D(l) of the QLV recursion: Pe (nominal) or l Pe (Cauchy) */
  double E_frame, W_frame; /* frame: the annulus's elastic energy and cumulative branch work at
                              its committed state, J (0 without a frame) */
} inst;

/* The model, the current phase and the state layout of one run. */
typedef struct run_ctx {
  const sim_model *m;
  const phase *ph;
  long rhs;
  int nstate;
  int iq, iw; /* index of q and of the first ledger slot */
  deap__annulus *ann; /* the frame (NULL without): quasi-static, the committed state is the
                         current one; dynamic, the annulus is solved at each trial stretch from
                         the state committed at frame_t (the electrode carries the mass) */
  int frame_live;
  double frame_t;
  int film_slack;    /* quasi-static: the active film ended the last step slack ... */
  double film_drv;   /* ... and its own driver then (the one at which its stress is zero) */
  double ywork[MAX_STATE], fwork[MAX_STATE], f0work[MAX_STATE];
} run_ctx;

/* Smooth quintic ramp s(u) = u^3 (10 - 15 u + 6 u^2) on [0, 1] and its derivatives. */
static inline double deap__smooth(double u) {
  return u <= 0 ? 0 : u >= 1 ? 1 : u * u * u * (10 + u * (-15 + 6 * u));
}
static inline double deap__dsmooth(double u) {
  return (u <= 0 || u >= 1) ? 0 : 30 * u * u * (1 - u) * (1 - u);
}
static inline double deap__d2smooth(double u) {
  return (u <= 0 || u >= 1) ? 0 : 60 * u * (1 - u) * (1 - 2 * u);
}

static inline double deap__sim_sum_h(const double *h, int n) {
  double s = 0;
  for (int k = 0; k < n; k++) s += h[k];
  return s;
}

/* Equibiaxial Yeoh nominal stress Pe = 2 (l - l^-5) W'(I1), I1 = 2 l^2 + l^-4, and dPe/dl: the
 * same formula as deap_yeoh_stress(DEAP_MODE_EQUIBIAXIAL) (tests/test_sim.c compares them),
 * written out without pow() because it is the inner loop of every phase. */
static inline double deap__sim_pe(const sim_model *m, double l, double *dpe) {
  const double il = 1 / l, il2 = il * il, il4 = il2 * il2, il5 = il4 * il, il6 = il4 * il2;
  const double x = 2 * l * l + il4 - 3;
  const double wp = m->C[0] + x * (2 * m->C[1] + 3 * m->C[2] * x);
  const double f = 2 * (l - il5);
  if (dpe) {
    const double wpp = 2 * m->C[1] + 6 * m->C[2] * x;
    *dpe = 2 * (1 + 5 * il6) * wp + f * wpp * (4 * l - 4 * il5);
  }
  return f * wp;
}

/* The driver of the active film's QLV recursion at stretch l and dD/dl (dd may be NULL): the
 * relaxed stress of the model's formulation (deap__qlv_driver). */
static inline double deap__sim_drv(const sim_model *m, double l, double *dd) {
  if (m->form == DEAP_FORM_QLV_NOMINAL) return deap__sim_pe(m, l, dd);
  double dpe;
  const double pe = deap__sim_pe(m, l, &dpe);
  return deap__qlv_driver(m->form, l, pe, dpe, dd);
}

/* Nominal stress of the active film from its driver D, internal variables h and stretch l, with
 * the slack cut where the stretch is imposed (imposed != 0: a position-controlled edge; under a
 * force the edge follows the film, which sits at the stretch of its own stress): a slack film
 * carries no stress. *taut (may be NULL) gets the stress before the cut. */
static inline double deap__sim_film_stress(const sim_model *m, double l, double D, const double *h,
                                           int imposed, double *taut) {
  const double P = deap__qlv_nominal(m->form, l, m->s_el * D + m->P_off + deap__sim_sum_h(h, m->nk));
  if (taut) *taut = P;
  return imposed && m->slack != DEAP_SLACK_NONE && P < 0 ? 0 : P;
}

/* The non-elastic part of the active film's edge force at stretch l with internal variables h,
 * N: the branches' stress L0 H0 sum h (divided by l for the Cauchy driver); where the film is
 * slack (its force cut at zero) the rest of its zero force, minus the elastic branch's, so that
 * the elastic energy (deap__sim_elastic_energy) plus this force's work is the film's work. */
static inline double deap__sim_visc_force(const sim_model *m, double l, const double *h,
                                           int imposed) {
  if (imposed && m->slack != DEAP_SLACK_NONE) {
    double taut;
    deap__sim_film_stress(m, l, deap__sim_drv(m, l, NULL), h, imposed, &taut);
    if (taut < 0)
      return -m->L0 * m->H0 * (m->s_el * deap__sim_pe(m, l, NULL) + deap__qlv_nominal(m->form, l, m->P_off));
  }
  return m->L0 * m->H0 * deap__qlv_nominal(m->form, l, deap__sim_sum_h(h, m->nk));
}

/* The frame of a model: the annulus around a disk of the electrode's reference area L0^2 in a
 * window of area L0^2 / r, outer edge at lp (src/sim_frame.c); dynamic != 0 for the lumped-mass
 * integration (a coarser default mesh). *out NULL when m has no frame. */
int deap__sim_frame_open(const sim_model *m, int dynamic, deap__annulus **out, deap_error *err);

/* Edge force of the frame on the electrode (N, per edge of the equivalent square) and its
 * stiffness -dF/dl with the elastic tangent weighted by k_el (N per unit stretch). */
double deap__sim_frame_force(const sim_model *m, const deap__annulus *a);
double deap__sim_frame_stiffness(const sim_model *m, const deap__annulus *a, double k_el);

/* Film resistance at stretch l, ohm (INFINITY = no leakage). */
static inline double deap__sim_film_rp(const sim_model *m, double l) {
  if (isfinite(m->rho_e)) return m->rho_e * m->H0 / (m->L0 * m->L0 * l * l * l * l);
  return m->Rp;
}

/* Capacitance of the active film at stretch l, F. */
static inline double deap__sim_cap(const sim_model *m, double l) {
  const double l2 = l * l;
  return m->eps * m->L0 * m->L0 * l2 * l2 / m->H0;
}

/* Electrostatic edge force at film voltage V, N. */
static inline double deap__sim_fes(const sim_model *m, double l, double V) {
  return m->eps * V * V * l * l * l * m->L0 / m->H0;
}

/* The imposed stretch of a position-controlled phase at cycle time t, its rate and acceleration
 * (rate and acceleration may be NULL): the phase's quintic ramp, or the scene's sine. */
void deap__sim_position(const sim_model *m, const phase *ph, double t, double *l, double *v,
                        double *a);

/* Evaluate everything at time t for state y (layout of c). Position phases take l, v, a from the
 * schedule. */
void deap__sim_evaluate(const run_ctx *c, double t, const double *y, inst *x);

/* Elastic energy of the film (and the frame) at stretch l, J (src/sim_qs.c). */
double deap__sim_elastic_energy(const run_ctx *c, double l);

/* ---------- limits and statistics along the trajectory (src/sim_limits.c) ---------- */

typedef struct tracker {
  const deap_scene *s;
  const sim_model *m;
  double pull_V;           /* pull-in voltage (NAN: none) */
  int pull_applies;
  deap_sim_result *res;
  sim_stats *st;
  int record;              /* 1 during the reported cycle */
  double l_prev, t_prev, pe_prev;
  int have_prev;
  const deap_sim_options *o;
  size_t n_buf;
  int stop;
  double pe_lp;            /* Pe(lp) */
} tracker;

/* Record one sample of the reported cycle: margins, extremes, bound statistics, trajectory out
 * (sets tr->stop when the callback asks). */
void deap__sim_track(tracker *tr, const run_ctx *c, double t_cycle, const inst *x);

/* The model a pull-in estimate uses (terms slower than the active phase frozen, faster relaxed;
 * long_term: every term relaxed, the g_inf law) and the agent force at the end of the active
 * phase. */
void deap__sim_pull_model(const deap_material *mat, const deap_scene *s, int long_term,
                          sim_model *m, double *F1);

/* Upper end of the stretch range the equilibrium-curve searches cover: 20 lp, or just below
 * lp / sqrt(r) where the electrode would reach the frame's window edge (r(A) = r(B)). */
double deap__sim_search_max(const sim_model *m);

/* Pull-in on the equilibrium curve of model m from lp (NAN, NAN if none in the searched range). */
int deap__sim_pull_in_model(const sim_model *m, double F1, double *stretch, double *voltage);

/* The long-term check: the equilibrium under the highest voltage the scene holds under a load
 * (actuation or harvesting) with the g_inf law alone, its margins and the limit it crosses. */
void deap__sim_long_term(const deap_material *mat, const deap_scene *s, deap_sim_result *res);

/* ---------- one run: shared state of the phase steppers ---------- */

typedef struct sim_run {
  const sim_model *m;
  const deap_sim_options *o;
  const deap_integrator_desc *id;
  run_ctx c;
  tracker tr;
  phase ph[3];
  double y[MAX_STATE];
  gsl_root_fdfsolver *nw;
  gsl_root_fsolver *br;
  long evals;        /* quasi-static residual evaluations */
  int nqs, nsm;      /* quasi-static steps and samples per phase */
  int last;          /* 1 in the reported cycle */
  deap_sim_result *res;
  sim_stats *st;
  deap__annulus *frame0; /* the frame's state before the current quasi-static step */
} sim_run;

/* March phase p quasi-statically (src/sim_qs.c). Returns 0, DEAP_EUNSTABLE, DEAP_ESTOPPED. */
int deap__sim_qs_phase(sim_run *r, int p, deap_error *err);

/* Integrate phase p with the GSL odeiv2 driver (src/sim_ode.c). Returns 0, DEAP_ENOMEM,
 * DEAP_ESOLVER, DEAP_ENOCONV, DEAP_ESTOPPED. */
int deap__sim_ode_phase(sim_run *r, int p, deap_error *err);

/* Build the model of a plan (plan NULL: keep everything). */
void deap__sim_model(const deap_material *mat, const deap_scene *scene, const sim_plan *plan,
                     sim_model *m);

/* Run one simulation of a model; fills result (cycle + limits) and stats. A dynamic run stops
 * with DEAP_ENOCONV and stats->over_budget set after o->dynamic_step_budget ODE steps per cycle
 * when that is > 0: deap__simulate_plan passes a budget only to the run that undoes the
 * quasi-static reduction on its own (every other run gets 0). */
int deap__sim_run(const sim_model *m, const deap_material *mat, const deap_scene *scene,
                  const deap_sim_options *o, int quasi_static, deap_sim_result *res,
                  sim_stats *stats, deap_error *err);

/* The state of a run between cycles (src/sim_cycles.c): the stretch, its rate and the active
 * film's internal variables (the layout of sim_run.y; charge and ledger unused), and the frame's
 * annulus (NULL without a frame; owned by the state, deap__sim_state_free). */
typedef struct sim_state {
  double y[MAX_STATE];
  int film_slack;       /* the film ended slack, with its own driver film_drv (run_ctx) */
  double film_drv;
  deap__annulus *frame;
} sim_state;

/* Free what a state owns (its frame); NULL is a no-op. */
void deap__sim_state_free(sim_state *s);

/* deap__sim_run from state start (NULL: relaxed at lp, h = 0) instead of rest, leaving the state
 * at the end of the run in *end (NULL: not wanted; its frame is cloned or assigned). */
int deap__sim_run_state(const sim_model *m, const deap_material *mat, const deap_scene *scene,
                        const deap_sim_options *o, int quasi_static, const sim_state *start,
                        sim_state *end, deap_sim_result *res, sim_stats *stats, deap_error *err);

/* The high-frequency loss tangent at angular frequency w (rad/s) that the fit's Prony terms
 * cannot resolve (src/fidelity.c): tan(n pi / 2) from the fit's log-slope n over [tau_fast,
 * 5 tau_fast] when w tau_fast > 10; -1 when w is resolved; 0 without Prony terms. slope and
 * t_from_s (may be NULL) receive n and tau_fast. */
double deap__fidelity_unseen_loss(const deap_material *mat, double w, double *slope,
                                  double *t_from_s);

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

/* deap_simulate starting from plan `start` instead of the scene's time-scale plan (NULL: the
 * scene's), with the same bounds and the same re-run of a reduction whose bound is too large;
 * the plan that ran into *used (NULL: not wanted). Monte Carlo samples start from the centre's
 * final plan: one run each instead of a reduced trial and a re-run (src/uncertainty.c). */
int deap__simulate_plan(const deap_material *mat, const deap_scene *scene,
                        const deap_sim_options *o, const sim_plan *start, sim_plan *used,
                        deap_sim_result *res, deap_error *err);

/* Elastic edge stiffness of the active film at stretch l (no voltage), N per unit stretch, with
 * the instantaneous response (all terms unrelaxed). */
double deap__sim_stiffness_instant(const deap_material *mat, const deap_scene *scene, double l);

#endif
