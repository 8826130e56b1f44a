/* deapfit: the dielectric elastomer generator (DEG) cycle simulator. Scenes (one use of a film),
 * quasi-static and dynamic cycles of an equibiaxial membrane, failure limits, scene fidelity and
 * sweeps. Equations: docs/model.md sections 3-4, the consistent forms (the paper's typos are
 * noted in src/sim.c); the simulator's choices: docs/simulator.md (both installed in
 * share/doc/deapfit). All quantities SI (m, s, kg, V, F, J, Pa) unless a name says otherwise. */
#ifndef DEAPFIT_SIM_H
#define DEAPFIT_SIM_H

#include "deapfit/export.h"
#include "deapfit/error.h"
#include "deapfit/model.h"
#include <stddef.h>
#include <stdio.h>

#ifdef __cplusplus
extern "C" {
#endif

/* Vacuum permittivity, F/m (CODATA 2018). */
#define DEAP_EPSILON0 8.8541878128e-12

/* ---------------------------------------------------------------------------------------------
 * Scenes
 * ------------------------------------------------------------------------------------------- */

/* Cycle type: how the film is biased during the active (harvesting) phase. */
typedef enum deap_cycle_kind {
  DEAP_CYCLE_CONSTANT_VOLTAGE = 0, /* "constant-voltage": film held at the poling voltage */
  DEAP_CYCLE_CONSTANT_CHARGE = 1   /* "constant-charge": primed at lmax, then isolated */
} deap_cycle_kind;

/* Mechanical boundary condition of the electroded (active) membrane. */
typedef enum deap_boundary {
  DEAP_BOUNDARY_PRESCRIBED = 0, /* "prescribed": the stretch history is imposed in every phase */
  DEAP_BOUNDARY_DEAD_LOAD = 1,  /* "dead-load": free membrane; edge force imposed while active */
  DEAP_BOUNDARY_FRAME = 2       /* "frame": active area inside a passive pre-stretched film whose
                                   outer edge is fixed: an axisymmetric passive annulus around
                                   the electrode (docs/simulator.md, "The frame") */
} deap_boundary;

/* How the film gets from lmin to lmax. */
typedef enum deap_actuation {
  DEAP_ACTUATION_MECHANICAL = 0, /* "mechanical": stretched by the load to lmax = lp * lact */
  DEAP_ACTUATION_ELECTRICAL = 1  /* "electrical": expanded by an actuation voltage (the paper's
                                    experiment, section 4.2); lmax is the equilibrium reached */
} deap_actuation;

/* Which dynamics to run. */
typedef enum deap_dynamics {
  DEAP_DYNAMICS_AUTO = 0,        /* "auto": the fidelity analysis decides (inertia or not) */
  DEAP_DYNAMICS_QUASI_STATIC = 1,/* "quasi-static": equilibrium at every time step, no inertia */
  DEAP_DYNAMICS_DYNAMIC = 2      /* "dynamic": equation of motion with the moving mass */
} deap_dynamics;

/* Shape of a prescribed stretch history. */
typedef enum deap_waveform {
  DEAP_WAVEFORM_SMOOTH = 0, /* "smooth": quintic ramps lp -> lmax (stretch phase) -> lp (active),
                               held at lp (return) */
  DEAP_WAVEFORM_SINE = 1    /* "sine": l(t) = lp + (lmax - lp) (1 - cos(2 pi f t)) / 2 over the
                               whole cycle (a dynamic mechanical test; prescribed boundary and
                               mechanical actuation only); the phases keep their electrical roles */
} deap_waveform;

/* Breakdown law E_b(l) = E_b0 * l^a (a = 0: constant). */
typedef struct deap_breakdown {
  double field_V_per_m; /* E_b0, V/m; default 140e6 (the paper's field cap, section 3.2) */
  double exponent;      /* a, -; default 0 (constant) */
} deap_breakdown;

#define DEAP_SCENE_TEXT 512
/* Largest stretch lp * lact a scene may reach (area stretch 900, 25 times the default rupture
 * limit): room to explore beyond rupture, not so far that the solvers only grind. */
#define DEAP_SCENE_STRETCH_CAP 30.0
/* Largest relative permittivity of a scene: the model's linear dielectric (VHB 4910 has 4.7; the
 * filled elastomers of the literature reach a few hundred). */
#define DEAP_SCENE_PERMITTIVITY_MAX 1e4
/* Thinnest reference film of a scene, m (100 nm: below it a film has no bulk properties; the
 * thickest is its own side, a membrane). */
#define DEAP_SCENE_THICKNESS_MIN_M 1e-7

/* One use of a film. Geometry is held in the reference (unstretched) state; the parser also takes
 * it at pre-stretch (side and thickness as the paper gives them) and converts. Defaults are those
 * of deap_scene_init. */
typedef struct deap_scene {
  char name[64];                  /* label, default "scene" */
  char description[DEAP_SCENE_TEXT];
  double side_m;                  /* reference side L0 of the active square, m (required) */
  double thickness_m;             /* reference thickness H0, m (required) */
  double prestretch;              /* lp = lmin, - (default 1) */
  double stretch_act;             /* lact, lmax = lp * lact (default 1; mechanical actuation) */
  deap_cycle_kind cycle;          /* default constant voltage */
  double voltage_V;               /* poling (harvesting) voltage at lmax, V (required unless field) */
  double actuation_voltage_V;     /* electrical actuation only, V (default 0) */
  double frequency_Hz;            /* cycle frequency, Hz (default 1) */
  double phase_fraction[3];       /* stretch, active, return shares of the period (default 1/3) */
  deap_boundary boundary;         /* default dead-load */
  double area_ratio;              /* frame: electrode / window area at pre-stretch, 0 < r < 1
                                     (0.25); or give window_area_at_prestretch_m2 in the file */
  int frame_elements;             /* frame: elements of the annulus, 0 = default (32), 4..4096 */
  deap_actuation actuation;       /* default mechanical */
  deap_dynamics dynamics;         /* default auto */
  double mass_kg;                 /* moving mass m, kg; NAN (default) = film mass rho L0^2 H0 */
  double gravity_m_per_s2;        /* weight m g on the edge (dead-load only), default 0 */
  double density_kg_per_m3;       /* film density, default 960 (VHB, model.md section 3) */
  double permittivity;            /* relative permittivity er, default 4.7 (model.md section 3) */
  deap_breakdown breakdown;       /* default constant 140 MV/m */
  double film_resistance_ohm;     /* Rp, ohm, constant; INFINITY = no leakage (default) */
  double resistivity_ohm_m;       /* volume resistivity; if finite Rp(l) = rho_e H0/(L0^2 l^4);
                                     INFINITY (default) = use film_resistance_ohm */
  double series_resistance_ohm;   /* Re, ohm, default 0 */
  double rupture_area_stretch;    /* limit on l^2, default 36 (paper section 3.2), at most 900 */
  deap_waveform waveform;         /* "stretch_waveform": prescribed stretch shape, default smooth */
} deap_scene;

/* Options of the scene reader. */
typedef struct deap_scene_options {
  int allow_unknown_keys; /* 0 (default): an unknown key is DEAP_ESCENE naming it */
} deap_scene_options;

/* Default reader options. */
DEAP_API deap_scene_options deap_scene_default_options(void);

/* Fill a scene with every default (geometry and voltage NAN: a scene must give them). */
DEAP_API void deap_scene_init(deap_scene *scene);

/* The built-in default scene: the paper's design study inside every limit (lp = 3 stretched to
 * 0.95 of the rupture stretch, lmax = 5.7, poled at 0.95 of the 140 MV/m field cap, 10 Hz, 1 cm
 * side and 1 mm reference thickness). Identical to datasets/scenes/paper-design-lp3.json. */
DEAP_API void deap_scene_default(deap_scene *scene);

/* Parse a scene from JSON text; label names the source in messages (may be NULL). opts may be
 * NULL (defaults). Returns 0, DEAP_EPARSE for malformed JSON, DEAP_ESCENE for an unknown key,
 * missing/negative geometry, stretch < 1, contradictory fields or a poling field beyond breakdown
 * at the start; err->column_name holds the offending key. */
DEAP_API int deap_scene_parse(const char *json_text, const char *label,
                              const deap_scene_options *opts, deap_scene *scene, deap_error *err);

/* Read and parse a scene file (as deap_scene_parse; DEAP_EIO if unreadable). */
DEAP_API int deap_scene_read(const char *path, const deap_scene_options *opts, deap_scene *scene,
                             deap_error *err);

/* Check a scene built in code: same rules as the parser. Returns 0 or DEAP_ESCENE. */
DEAP_API int deap_scene_validate(const deap_scene *scene, deap_error *err);

/* The scene as a JSON object text in the file format (caller frees with free()); NULL on OOM. */
DEAP_API char *deap_scene_to_json(const deap_scene *scene);

/* Names of the enumerations as used in the files ("constant-voltage", "dead-load", ...). */
DEAP_API const char *deap_cycle_name(deap_cycle_kind c);
DEAP_API const char *deap_boundary_name(deap_boundary b);
DEAP_API const char *deap_actuation_name(deap_actuation a);
DEAP_API const char *deap_dynamics_name(deap_dynamics d);
DEAP_API const char *deap_waveform_name(deap_waveform w);

/* Derived quantities of a scene. */
/* lp * lact (mechanical actuation) */
DEAP_API double deap_scene_lmax(const deap_scene *scene);
/* rho L0^2 H0, kg */
DEAP_API double deap_scene_film_mass(const deap_scene *scene);
/* mass_kg or the film mass, kg */
DEAP_API double deap_scene_moving_mass(const deap_scene *scene);
/* e0 er L0^2 l^4 / H0 at stretch l, F */
DEAP_API double deap_scene_capacitance(const deap_scene *scene, double stretch);
/* E_b(l), V/m */
DEAP_API double deap_scene_breakdown_field(const deap_scene *scene, double stretch);

/* ---------------------------------------------------------------------------------------------
 * Simulation
 * ------------------------------------------------------------------------------------------- */

/* ODE integrator descriptor (GSL odeiv2 step type), selected by name. */
typedef struct deap_integrator_desc {
  const char *name;     /* "explicit" (rk8pd), "rkf45", "implicit" (msbdf), "bsimp", "rk4imp" */
  const char *gsl_name; /* the GSL step type it uses */
  int implicit;         /* nonzero: needs the Jacobian */
} deap_integrator_desc;

/* Integrator by name; NULL if unknown. */
DEAP_API const deap_integrator_desc *deap_integrator_get(const char *name);

/* One trajectory sample. */
typedef struct deap_sim_sample {
  double time_s;       /* from the start of the cycle */
  int phase;           /* 0 stretch, 1 active, 2 return */
  double stretch;      /* l, - */
  double velocity;     /* dl/dt, 1/s */
  double voltage_V;    /* film voltage */
  double charge_C;     /* film charge */
  double capacitance_F;
  double field_V_per_m;
  double stress_Pa;    /* nominal stress of the active film, P (QLV) */
  double force_N;      /* external (agent + weight) edge force */
  double leakage_current_A; /* V / Rp(l) through the film's own resistance, A (0 without
                               leakage or where the fidelity analysis dropped it) */
} deap_sim_sample;

/* Trajectory callback: return nonzero to stop the simulation (deap_simulate: DEAP_ESTOPPED). */
typedef int (*deap_sim_trajectory_fn)(const deap_sim_sample *sample, void *user_data);

/* Simulation options. */
typedef struct deap_sim_options {
  int full;                     /* nonzero: the complete model (inertia, every Prony term, leakage,
                                   gravity), dynamic; default 0 (the scene's fidelity decides) */
  deap_dynamics dynamics;       /* override the scene's choice; AUTO (default) = scene's */
  const char *integrator;       /* "explicit" (default) or "implicit" or a name above */
  double rtol;                  /* ODE relative tolerance, default 1e-8 */
  double atol;                  /* ODE absolute tolerance on scaled states, default 1e-10 */
  int qs_steps;                 /* quasi-static time steps per phase, default 64 */
  int cycles;                   /* cycles simulated from the relaxed state; the last reported (1) */
  double fidelity_tol;          /* drop a term whose bound is below tol * |energy|, default 1e-3 */
  long dynamic_step_budget;     /* ODE steps per simulated cycle that undoing a quasi-static
                                   reduction on its own (its inertia bound above the tolerance)
                                   may spend, default 20000; over it the run stays quasi-static
                                   with the bound stated (item action "over-budget"). <= 0: no
                                   budget. Not applied when the options ask for dynamics
                                   (dynamics DYNAMIC, full) */
  long max_steps;               /* ODE steps one run may take in all, default 0 = no limit; past
                                   it the run fails with DEAP_ENOCONV (the uncertainty
                                   propagation gives each sample such a budget) */
  int samples_per_phase;        /* trajectory samples per phase, default 100 */
  deap_sim_trajectory_fn trajectory; /* optional, called per sample of the reported cycle */
  void *user_data;
  deap_sim_sample *buffer;      /* optional caller buffer of buffer_len samples (filled in order) */
  size_t buffer_len;
} deap_sim_options;

/* Default options. */
DEAP_API deap_sim_options deap_sim_default_options(void);

/* Checks of every completed cycle (deap_simulate): the energy ledger closes to its stated error
 * bound or DEAP_SIM_LEDGER_TOL of its largest term, else DEAP_ESOLVER; the first-order series
 * loss stays at most DEAP_SIM_SERIES_LOSS_MAX of the energy converted, else DEAP_ESCENE (the
 * scene's series_resistance_ohm is outside the model). */
#define DEAP_SIM_LEDGER_TOL 1e-3
#define DEAP_SIM_SERIES_LOSS_MAX 0.1

/* Failure limits along the trajectory. */
enum deap_limit_id {
  DEAP_LIMIT_RUPTURE = 0,    /* "rupture": area stretch l^2 <= rupture_area_stretch */
  DEAP_LIMIT_BREAKDOWN = 1,  /* "breakdown": E = V l^2/H0 <= E_b(l) */
  DEAP_LIMIT_PULL_IN = 2,    /* "pull-in": where the voltage controls and the equilibrium curve
                                has a pull-in, 1 - V / V_pull-in; otherwise the force-controlled
                                balance keeps a positive stiffness (electrostatic softening
                                3 F_es/l, or -5 F_es/l at constant charge, below the tangent) */
  DEAP_LIMIT_TENSION = 3,    /* "loss-of-tension": in-plane Cauchy stress minus Maxwell >= 0 */
  DEAP_N_LIMITS = 4
};

/* Name of a limit ("rupture", "breakdown", "pull-in", "loss-of-tension"). */
DEAP_API const char *deap_limit_name(int limit);

/* One reduction decided by the fidelity analysis. */
typedef struct deap_fidelity_item {
  char name[32];         /* "inertia", "prony_1", "leakage", "gravity", "numerical" */
  char action[24];       /* "kept", "dropped", "folded-relaxed", "folded-frozen" */
  double ratio;          /* the time-scale ratio that decided (e.g. tau_k / phase time) */
  double force_error_N;  /* bound on the edge-force error the reduction causes */
  double bound_J;        /* bound on the error of energy_converted / energy_harvested */
} deap_fidelity_item;

#define DEAP_MAX_FIDELITY_ITEMS (DEAP_MAX_PRONY + 6)

/* Result of one cycle. Energies per cycle, J; sign convention: energy delivered to the electrical
 * side is positive (energy_converted = -int 1/2 V^2 dC over the harvesting phase). Opaque (the
 * pattern of deap_params, deapfit/params.h): create it with deap_sim_result_alloc, fill it with
 * deap_simulate, read it through the getters below, free it with deap_sim_result_free. */
typedef struct deap_sim_result deap_sim_result;

/* A new zeroed result; NULL when out of memory. */
DEAP_API deap_sim_result *deap_sim_result_alloc(void);

/* Free a result; NULL is a no-op. */
DEAP_API void deap_sim_result_free(deap_sim_result *r);

/* The scalar quantities of a result, read with deap_sim_result_value. Units as the names. */
typedef enum deap_sim_quantity {
  DEAP_SIM_STRETCH_MAX = 0,          /* "stretch_max", - */
  DEAP_SIM_STRETCH_MIN,              /* "stretch_min", - */
  DEAP_SIM_CAPACITANCE_MAX_F,        /* "capacitance_max_F": at the start of the active phase */
  DEAP_SIM_CAPACITANCE_MIN_F,        /* "capacitance_min_F": at its end */
  DEAP_SIM_CHARGE_MOVED_C,           /* "charge_moved_C": returned to the source, active phase */
  DEAP_SIM_VOLTAGE_MAX_V,            /* "voltage_max_V": highest film voltage */
  DEAP_SIM_ENERGY_CONVERTED_J,       /* "energy_converted_J": mechanical -> electrical, active */
  DEAP_SIM_ACTUATION_ENERGY_J,       /* "actuation_energy_J": conversion in the other phases */
  DEAP_SIM_ACTUATION_J,              /* "actuation_J": electrical energy spent on actuation */
  DEAP_SIM_LEAKAGE_LOSS_J,           /* "leakage_loss_J": int V^2/Rp dt */
  DEAP_SIM_SERIES_LOSS_J,            /* "series_loss_J": int Re I^2 dt */
  DEAP_SIM_LOSSES_J,                 /* "losses_J": leakage + series */
  DEAP_SIM_ENERGY_NET_J,             /* "energy_net_J": converted - actuation - losses */
  DEAP_SIM_ENERGY_HARVESTED_J,       /* "energy_harvested_J": what the user keeps (net) */
  DEAP_SIM_ENERGY_PAPER_CONVENTION_J,/* "energy_paper_convention_J": 1/2 (Cmax - C(lp)) V^2 */
  DEAP_SIM_MASS_FOR_DENSITY_KG,      /* "mass_for_density_kg": film mass rho L0^2 H0 */
  DEAP_SIM_ENERGY_DENSITY_J_PER_KG,  /* "energy_density_J_per_kg": harvested / film mass */
  DEAP_SIM_POWER_W,                  /* "power_W": harvested * frequency */
  DEAP_SIM_WORK_IN_J,                /* "work_in_J": mechanical work of the load on the film */
  DEAP_SIM_DISSIPATED_J,             /* "dissipated_J": into the viscous (Prony) branches */
  DEAP_SIM_SNAP_LOSS_J,              /* "snap_loss_J": across quasi-static jumps */
  DEAP_SIM_ELASTIC_CHANGE_J,         /* "elastic_change_J": stored hyperelastic energy change */
  DEAP_SIM_KINETIC_CHANGE_J,         /* "kinetic_change_J" */
  DEAP_SIM_ENERGY_BALANCE_RESIDUAL_J,/* "energy_balance_residual_J": work_in minus the ledger */
  DEAP_SIM_PERIOD_S,                 /* "period_s" */
  DEAP_SIM_PULL_IN_STRETCH,          /* "pull_in_stretch": NAN if none */
  DEAP_SIM_PULL_IN_VOLTAGE_V,        /* "pull_in_voltage_V" */
  DEAP_SIM_PULL_IN_SEARCH_MAX_STRETCH, /* "pull_in_search_max_stretch" */
  DEAP_SIM_LONG_TERM_VOLTAGE_V,      /* "long_term_voltage_V": NAN: no voltage held under load */
  DEAP_SIM_LONG_TERM_STRETCH,        /* "long_term_stretch": NAN: creep to pull-in */
  DEAP_SIM_LONG_TERM_TIME_S,         /* "long_term_time_s": the slowest Prony tau */
  DEAP_SIM_ERROR_BOUND_J,            /* "error_bound_J": fidelity bound on energies */
  DEAP_SIM_WORK_ERROR_BOUND_J,       /* "work_error_bound_J": bound on work_in and dissipated */
  DEAP_SIM_NATURAL_PERIOD_S,         /* "natural_period_s": moving mass on the stiffness */
  DEAP_SIM_LEAKAGE_TIME_S,           /* "leakage_time_s": Rp C; INFINITY without leakage */
  DEAP_SIM_N_QUANTITIES
} deap_sim_quantity;

/* Name of a quantity (as the comments above); NULL if out of range. */
DEAP_API const char *deap_sim_quantity_name(deap_sim_quantity q);

/* ---- Getters. r must not be NULL. ---- */

/* A scalar quantity; NAN if q is out of range. */
DEAP_API double deap_sim_result_value(const deap_sim_result *r, deap_sim_quantity q);
/* 1: the cycle ran to the end; 0: stopped by an instability. */
DEAP_API int deap_sim_result_completed(const deap_sim_result *r);
/* 1: completed inside every limit (the energies describe an operating point). */
DEAP_API int deap_sim_result_energy_valid(const deap_sim_result *r);
/* Margin of a limit (deap_limit_id): min over the trajectory of 1 - value/limit; NAN = n/a or
 * limit out of range. */
DEAP_API double deap_sim_result_margin(const deap_sim_result *r, int limit);
/* First time the margin of a limit went negative, s; NAN = never (or out of range). */
DEAP_API double deap_sim_result_limit_time(const deap_sim_result *r, int limit);
/* Long-term margin (rupture, breakdown, pull-in) under the held voltage; NAN = n/a. */
DEAP_API double deap_sim_result_long_term_margin(const deap_sim_result *r, int limit);
/* First limit crossed, the smallest margin, the limit crossed in the long term (-1: none). */
DEAP_API int deap_sim_result_first_limit(const deap_sim_result *r);
DEAP_API int deap_sim_result_binding_limit(const deap_sim_result *r);
DEAP_API int deap_sim_result_long_term_limit(const deap_sim_result *r);
/* 1: inertia dropped (quasi-static run); 1: the complete model was forced. */
DEAP_API int deap_sim_result_quasi_static(const deap_sim_result *r);
DEAP_API int deap_sim_result_full(const deap_sim_result *r);
/* Prony terms kept by the fidelity analysis. */
DEAP_API int deap_sim_result_prony_kept(const deap_sim_result *r);
/* Integrator name of a dynamic run, "none" for quasi-static (static storage). */
DEAP_API const char *deap_sim_result_integrator(const deap_sim_result *r);
/* Warnings, "; "-separated ("" when none); valid as long as r. */
DEAP_API const char *deap_sim_result_warnings(const deap_sim_result *r);
/* Fidelity reductions: the count, and item i (NULL when i >= count); valid as long as r. */
DEAP_API size_t deap_sim_result_n_items(const deap_sim_result *r);
DEAP_API const deap_fidelity_item *deap_sim_result_item(const deap_sim_result *r, size_t i);
/* Solver statistics: ODE or quasi-static steps, right-hand side or residual evaluations, and
 * the trajectory samples written to the caller's buffer. */
DEAP_API long deap_sim_result_steps(const deap_sim_result *r);
DEAP_API long deap_sim_result_rhs_evals(const deap_sim_result *r);
DEAP_API size_t deap_sim_result_n_samples(const deap_sim_result *r);

/* Simulate the scene's cycle on a material into result (from deap_sim_result_alloc). opts may be
 * NULL (defaults). Returns 0 (check deap_sim_result_completed and _first_limit), DEAP_ESCENE for
 * an invalid scene, DEAP_EINVAL for bad options, DEAP_EUNSTABLE when no equilibrium exists in a
 * quasi-static phase (pull-in: the result holds the limits up to that point),
 * DEAP_ESOLVER/DEAP_ENOCONV for integrator failures, an energy ledger that does not close
 * (DEAP_ESOLVER) or a run past options max_steps (DEAP_ENOCONV), DEAP_ESCENE for a series loss
 * beyond the first-order model (DEAP_SIM_LEDGER_TOL, DEAP_SIM_SERIES_LOSS_MAX above). */
DEAP_API int deap_simulate(const deap_material *mat, const deap_scene *scene,
                           const deap_sim_options *opts, deap_sim_result *result, deap_error *err);

/* Pull-in (electromechanical instability) of the scene's active phase under voltage control: the
 * first maximum of V on the equilibrium curve from lp, with the stiffness the cycle time scale
 * sees. stretch/voltage NAN if V rises monotonically up to stretch 20 lp (with a frame: up to
 * just below lp / sqrt(area_ratio), where the passive ring collapses). Returns 0 or
 * DEAP_ESCENE. */
DEAP_API int deap_pull_in(const deap_material *mat, const deap_scene *scene, double *stretch,
                          double *voltage_V, deap_error *err);

/* The result (with the scene echo, units and fidelity) as a JSON document with the keys "scene",
 * "units", "cycle", "limits", "fidelity", "solver". Caller frees with free(); NULL on OOM. */
DEAP_API char *deap_sim_result_to_json(const deap_scene *scene, const deap_sim_result *result);

/* ---------------------------------------------------------------------------------------------
 * Many cycles: the periodic steady state (docs/simulator.md, "Many cycles")
 * ------------------------------------------------------------------------------------------- */

/* Options of deap_simulate_cycles. */
typedef struct deap_cycles_options {
  int steady;          /* 1 (default): find the periodic steady state; 0: run exactly `cycles`
                          cycles from rest and report the last */
  long cycles;         /* steady 0: cycles from rest, 1 .. 100000 (default 1); steady 1: the most
                          cycles the film may take to become periodic before the answer is "no
                          steady state" (default 10000000) */
  double tol;          /* periodicity: the change of every internal variable over a cycle below
                          tol times the stress scale of the cycle, and of the energies per
                          cycle below tol times the largest ledger term (default 1e-6) */
  int max_iterations;  /* cycles the periodic solve may run before giving up (default 40) */
} deap_cycles_options;

/* Default options (designated initializers). */
DEAP_API deap_cycles_options deap_cycles_default_options(void);

/* How the cycles went. Cycle numbers count from 1 (the cycle from rest). */
typedef struct deap_cycles_summary {
  int steady;               /* 1: a periodic steady state within `cycles` cycles */
  int method;               /* 0: periodic solve (shooting on the cycle map, each Prony mode's
                               periodic part in closed form), 1: cycles integrated one by one */
  long count;               /* steady: the first cycle after which the state and the energies
                               per cycle change by less than tol (from the decay of each Prony
                               mode about the periodic state); otherwise the cycles run */
  long count_slowest;       /* the same from the slowest integrated term alone (0: none) */
  double tol;               /* the tolerance used */
  double slowest_tau_s;     /* slowest integrated Prony time constant (0: none) */
  double decay_per_cycle;   /* exp(-period / slowest_tau): what is left of its transient after a
                               cycle */
  double stretch_mean_first;  /* time-mean stretch of the cycle from rest */
  double stretch_mean_last;   /* ... of the reported (steady or last) cycle */
  double creep_per_cycle;   /* change of the mean stretch from one cycle to the next at the
                               reported cycle (0 at a steady state; the ratchet otherwise) */
  int limit;                /* first limit crossed on the way, in any cycle (-1: none) */
  long limit_cycle;         /* the cycle that crosses it (0: none) */
  double time_to_limit_s;   /* from the start of the first cycle to that crossing, s (NAN) */
  int limit_extrapolated;   /* 1: no crossing within the cycles run; time_to_limit_s is the mean
                               stretch's creep extrapolated linearly to the rupture stretch */
  int iterations;           /* cycles the solver ran */
} deap_cycles_summary;

/* The generator over many cycles. first receives the cycle from rest (deap_simulate's result
 * with every slow term integrated, none frozen), last the steady (or last) cycle with its
 * fidelity bounds; both from deap_sim_result_alloc. opts as deap_simulate (its `cycles` is
 * ignored; a trajectory callback sees the reported cycle only); copts may be NULL (defaults).
 * Returns 0 (summary filled; summary->steady tells whether a steady state was found),
 * DEAP_EINVAL for bad options, and deap_simulate's codes for the first cycle. */
DEAP_API int deap_simulate_cycles(const deap_material *mat, const deap_scene *scene,
                                  const deap_sim_options *opts, const deap_cycles_options *copts,
                                  deap_sim_result *first, deap_sim_result *last,
                                  deap_cycles_summary *summary, deap_error *err);

/* The "cycles" JSON object (first and steady/last cycle blocks, count, creep, limit) as text;
 * caller frees with free(); NULL on OOM. */
DEAP_API char *deap_cycles_to_json(const deap_sim_result *first, const deap_sim_result *last,
                                   const deap_cycles_summary *summary);

/* ---------------------------------------------------------------------------------------------
 * Sweeps
 * ------------------------------------------------------------------------------------------- */

typedef enum deap_sweep_kind {
  DEAP_SWEEP_PRESTRETCH = 0, /* "prestretch": energy vs lp at the limits (paper figure 5) */
  DEAP_SWEEP_AREA = 1,       /* "area": operating area in (lp, lact) with each limit (figure 4) */
  DEAP_SWEEP_FREQUENCY = 2   /* "frequency": power vs frequency (0.1-100 Hz) */
} deap_sweep_kind;

/* Sweep kind from its name; 0 or DEAP_EINVAL. */
DEAP_API int deap_sweep_parse(const char *name, deap_sweep_kind *kind);

/* Sweep options. */
typedef struct deap_sweep_options {
  double lp_min, lp_max;   /* pre-stretch range, default 1.5 .. 6 */
  int n_lp;                /* default 19 */
  double lact_min, lact_max; /* area sweep, default 1.05 .. 4 */
  int n_lact;              /* default 40 */
  double f_min_Hz, f_max_Hz; /* default 0.1 .. 100 */
  int n_f;                 /* default 13 (log-spaced) */
  double field_fraction;   /* prestretch sweep: poling field = fraction * min(E_b, pull-in), 1 */
  deap_sim_options sim;    /* options of every simulation */
} deap_sweep_options;

/* Default sweep options. */
DEAP_API deap_sweep_options deap_sweep_default_options(void);

/* A sweep table: n_rows x n_cols doubles, row-major, with column names (owned by the table). */
typedef struct deap_table {
  size_t n_rows, n_cols;
  const char *const *columns; /* static names */
  double *data;
} deap_table;

/* Run a sweep on a base scene. Fills table (free with deap_table_free). Infeasible points hold NAN
 * energies and a nonzero "limit" column (first limit + 1). Returns 0, DEAP_ENOMEM, DEAP_ESCENE. */
DEAP_API int deap_sweep(const deap_material *mat, const deap_scene *base, deap_sweep_kind kind,
                        const deap_sweep_options *opts, deap_table *table, deap_error *err);

/* Free a table's data; NULL and empty tables are no-ops. */
DEAP_API void deap_table_free(deap_table *table);

/* Write a table as CSV (".csv") or JSON (any other extension, or json != 0) through the atomic
 * writer; "-" writes to stdout. Returns 0, DEAP_EEXIST, DEAP_EIO. */
DEAP_API int deap_table_write(const char *path, const deap_table *table, int json, int overwrite,
                              deap_error *err);

#ifdef __cplusplus
}
#endif
#endif
