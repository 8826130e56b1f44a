/* The layout of the simulation result behind the opaque deap_sim_result of deapfit/sim.h.
 * Private: the library and the in-tree CLI, tests and tools include it; an embedder uses the
 * getters (src/sim_result_access.c). */
#ifndef DEAP_SIM_RESULT_INTERNAL_H
#define DEAP_SIM_RESULT_INTERNAL_H

#include "deapfit/sim.h"

#ifdef __cplusplus
extern "C" {
#endif

/* Result of one cycle. Energies per cycle, J; sign convention: energy delivered to the electrical
 * side is positive (energy_converted = -int 1/2 V^2 dC over the harvesting phase). */
struct deap_sim_result {
  int completed;                /* 1: the cycle ran to the end; 0: stopped by an instability */
  /* cycle */
  double stretch_max, stretch_min;
  double capacitance_max_F, capacitance_min_F; /* at the start/end of the active phase */
  double capacitance_plateau_start_F; /* after the quasi-static jump that opens the active phase
                                         (the paper's 4 kV -> 2 kV drop); capacitance_max_F
                                         without one (no jump, or a dynamic run) */
  double energy_step_J;         /* the conversion inside that jump, 1/2 V^2 (Cmax - C_plateau_
                                   start) at the active voltage; 0 without one */
  double charge_moved_C;        /* charge returned to the source in the active phase */
  double voltage_max_V;         /* highest film voltage */
  double energy_converted_J;    /* mechanical -> electrical in the active phase */
  double actuation_energy_J;    /* conversion in the other phases, signed as energy_converted:
                                   negative when an electrical actuation drives the film */
  double actuation_J;           /* electrical energy spent on actuation: -actuation_energy_J */
  double leakage_loss_J;        /* int V^2/Rp dt */
  double series_loss_J;         /* int Re I^2 dt */
  double losses_J;              /* electrical losses: leakage + series */
  double energy_net_J;          /* net electrical energy per cycle: converted - actuation -
                                   losses */
  double energy_harvested_J;    /* what the user keeps: energy_net_J */
  double energy_paper_convention_J; /* the paper's 1/2 (Cmax - C(lp)) V^2 at constant voltage
                                       (1/2 Q^2 (1/C(lp) - 1/Cmax) at constant charge) */
  double mass_for_density_kg;   /* film mass rho L0^2 H0 */
  double energy_density_J_per_kg; /* harvested (net) / film mass */
  double power_W;               /* harvested (net) * frequency */
  double work_in_J;             /* mechanical work of the load (agent and weight) on the film */
  double dissipated_J;          /* work into the viscous (Prony) branches */
  double snap_loss_J;           /* work of the out-of-balance force across the quasi-static jumps
                                   at voltage steps under force control (a mechanical loss: the
                                   kinetic energy of the snap, damped away) */
  double elastic_change_J;      /* change of stored hyperelastic energy over the cycle */
  double kinetic_change_J;      /* change of kinetic energy over the cycle */
  double energy_balance_residual_J; /* work_in - (converted + actuation + dissipated + snap +
                                       elastic + kinetic); rounding or solver tolerance */
  int energy_valid;             /* 1: completed inside every limit (the energies describe an
                                   operating point); 0: a limit was crossed or the run stopped */
  double period_s;
  /* limits */
  double margin[DEAP_N_LIMITS]; /* min over the trajectory of 1 - value/limit; NAN = n/a */
  double limit_time_s[DEAP_N_LIMITS]; /* first time the margin went negative; NAN = never */
  int first_limit;              /* first limit crossed (-1: none) */
  int binding_limit;            /* smallest margin (-1: none applies) */
  double pull_in_stretch;       /* on the active phase equilibrium curve; NAN if none */
  double pull_in_voltage_V;
  double pull_in_search_max_stretch; /* the curve was searched from lp up to this stretch */
  int pull_in_margin_kind;      /* what margin[pull-in] measures where it is smallest: 0 n/a,
                                   1 the voltage ratio 1 - V / V_pull-in, 2 the stiffness ratio
                                   1 - softening / stiffness (scales as V^2) */
  /* long term: the equilibrium under the highest voltage held under a load (actuation or
   * harvesting) with the long-term law g_inf Pe alone, where creep takes the film if the voltage
   * is held for several times the slowest relaxation time */
  double long_term_voltage_V;   /* NAN: no voltage held under a load */
  double long_term_stretch;     /* NAN: no equilibrium up to the search range (creep to pull-in) */
  double long_term_margin[DEAP_N_LIMITS]; /* rupture, breakdown, pull-in (1 - V/V_pull-in) */
  int long_term_limit;          /* limit crossed in the long term, -1: none */
  double long_term_time_s;      /* time scale of the creep: the slowest Prony tau, s */
  /* fidelity */
  int quasi_static;             /* 1: inertia dropped (or scene/option asked for it) */
  int full;                     /* 1: the complete model was forced */
  const char *integrator;       /* name used for dynamic runs, "none" for quasi-static */
  int n_prony_kept;
  size_t n_items;
  deap_fidelity_item items[DEAP_MAX_FIDELITY_ITEMS];
  double error_bound_J;         /* sum of item bounds on energy converted / harvested */
  double work_error_bound_J;    /* bound on work_in and dissipated */
  double natural_period_s;      /* of the moving mass on the film stiffness at lmax */
  double leakage_time_s;        /* Rp C (min over the cycle); INFINITY without leakage */
  /* solver statistics */
  long steps;                   /* ODE steps or quasi-static steps */
  long dynamic_steps_refused;   /* steps of a dynamic run that exceeded the options'
                                   dynamic_step_budget, the cycle then reported quasi-static
                                   (0: none) */
  long rhs_evals;               /* right-hand side or residual evaluations */
  size_t n_samples;             /* samples written to the buffer */
  char warnings[1024];
  /* the scene against the fit's tested range (deap_uq_check_range; range_checked 0: not done) */
  int range_checked, range_extrapolated;
  char range_note[384];
};

#ifdef __cplusplus
}
#endif
#endif
