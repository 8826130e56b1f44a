/* `deapfit simulate` and `deapfit sweep`: argv parsing, reading the parameter and scene files,
 * printing. The work is in the library (deap_simulate, deap_sweep). */
#include "cli_simulate.h"
#include "cli.h"
#include "cli_uq.h"
#include "cli_plot.h"
#include "uq_result_internal.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

enum {
  S_TRAJECTORY = CLI_ID_LOCAL,
  S_TRAJECTORY_RATE,
  S_FULL,
  S_INTEGRATOR,
  S_DYNAMICS,
  S_RTOL,
  S_CYCLES,
  S_CYCLE_TOL,
  S_KIND,
  S_SCENE
};

static int accept_integrator(const char *v) { return deap_integrator_get(v) ? 0 : -1; }
static int accept_kind(const char *v) {
  deap_sweep_kind k;
  return deap_sweep_parse(v, &k);
}

static const cli_opt sim_opts[] = {
    {.type = CLI_OPT_GROUP, .group = cli_opts_help},
    {.type = CLI_OPT_FLAG, .id = CLI_ID_JSON, .name = "--json", .help = "the result as JSON on stdout"},
    {.type = CLI_OPT_OUTPUT, .id = S_TRAJECTORY, .name = "--trajectory", .arg = "OUT.csv",
     .help = "write the cycle as a bench trace that measure reads: time [s],\n"
             "voltage [V] (across the active area), current [A] (into the\n"
             "film branch, positive while it charges), then the state\n"
             "(phase, stretch, charge, capacitance, ...; measure ignores it),\n"
             "with quiet rows before t = 0 and after the cycle"},
    {.type = CLI_OPT_POSITIVE, .id = S_TRAJECTORY_RATE, .name = "--trajectory-rate", .arg = "HZ",
     .unit = "Hz",
     .help = "sample every phase at HZ or more (default: 100 samples per\n"
             "phase, which measure needs at least)"},
    {.type = CLI_OPT_FLAG, .id = S_FULL, .name = "--full",
     .help = "the complete model (inertia, every Prony term, leakage, gravity)"},
    {.type = CLI_OPT_CHOICE, .id = S_INTEGRATOR, .name = "--integrator", .arg = "NAME",
     .choices = "explicit|implicit|rk8pd|rkf45|msbdf|bsimp|rk4imp", .accept = accept_integrator,
     .help = "explicit (rk8pd, default), implicit (msbdf), rkf45, bsimp, rk4imp"},
    {.type = CLI_OPT_CHOICE, .id = S_DYNAMICS, .name = "--dynamics", .arg = "MODE",
     .choices = "auto|quasi-static|dynamic", .def = "auto",
     .help = "auto (default: the scene decides), quasi-static, dynamic"},
    {.type = CLI_OPT_POSITIVE, .id = S_RTOL, .name = "--rtol", .arg = "X", .def = "1e-8",
     .example = "1e-8", .help = "ODE relative tolerance (1e-8)"},
    {.type = CLI_OPT_COUNT, .id = S_CYCLES, .name = "--cycles", .arg = "N|steady",
     .choices = "steady", .lo = 1, .hi = 100000, .def = "1",
     .help = "N cycles from the relaxed state (1 to 100000), the last\n"
             "reported; steady: until the cycle is periodic (the steady\n"
             "cycle reported, with the first, the count and the creep)"},
    {.type = CLI_OPT_POSITIVE, .id = S_CYCLE_TOL, .name = "--cycle-tol", .arg = "X", .def = "1e-6",
     .example = "1e-6",
     .help = "periodicity tolerance of --cycles steady (1e-6): relative\n"
             "change per cycle of the state and of the energies"},
    {.type = CLI_OPT_DIR, .id = CLI_ID_PLOT, .name = "--plot", .arg = "DIR",
     .help = "figures (PNG, SVG) and DIR/index.html: the cycle (stretch-\n"
             "voltage, charge-voltage), the operating area with each limit,\n"
             "energy against pre-stretch, power against frequency, the\n"
             "energy distribution of the uncertainty"},
    {.type = CLI_OPT_FLAG, .id = CLI_ID_FORCE, .name = "--force", .flags = CLI_OPT_FORCE,
     .help = "overwrite the trajectory file and the figures"},
    {.type = CLI_OPT_COUNT, .id = CLI_ID_SAMPLES, .name = "--samples", .alias = "--uq-samples",
     .arg = "N", .lo = 0, .hi = 1000000, .def = "1000",
     .help = "Monte Carlo samples of the uncertainty (1000; 0 = delta method\n"
             "only), when the parameter file carries a covariance or standard\n"
             "errors (the fit's noise-only covariance: iid residuals assumed)"},
    {.type = CLI_OPT_COUNT, .id = CLI_ID_SEED, .name = "--seed", .arg = "S", .lo = 0, .hi = -1,
     .def = "1", .help = "seed of the Monte Carlo (1)"},
    {.type = CLI_OPT_FLAG, .id = CLI_ID_NO_UNCERTAINTY, .name = "--no-uncertainty",
     .help = "skip the propagation"},
    {.type = CLI_OPT_END},
};

const cli_opt_table cli_simulate_table = {
    .command = "simulate", .help_cmd = "simulate", .width = 22, .opts = sim_opts,
    .usage =
        "Usage: deapfit simulate PARAMS.json [SCENE.json] [options]\n"
        "  Simulates one generator cycle of the scene (default: the paper's design scene,\n"
        "  lp = 3 stretched to 0.95 of the rupture stretch at 0.95 of the 140 MV/m field cap,\n"
        "  10 Hz) on the material of the parameter file.\n"};

/* The propagation of the file's own covariance, printed or attached to the JSON as
 * "uncertainty"; keep (may be NULL) receives it with its samples for the energy figure.
 * Returns 0 when it ran or was not wanted. */
static int sim_uncertainty(const char *params, const deap_scene *scene, const deap_uq_options *opt,
                           int json, char **doc, cli_plot_uq *keep) {
  deap_param_dist *d = malloc(sizeof *d);
  deap_uq_result *r = malloc(sizeof *r);
  deap_uq_options uo = *opt;
  const deap_uq_options *o = &uo;
  deap_error err;
  int rc = d && r && !cli_plot_uq_prepare(keep, &uo) ? deap_uq_dist_read(params, d, &err)
                                                     : CLI_ESIM; /* with the tested range */
  int any = 0;
  for (size_t i = 0; !rc && i < d->n; i++) any |= d->covariance[i * DEAP_UQ_MAX_P + i] > 0;
  if (!rc && any) {
    rc = cli_uq_run(NULL, scene, o, d, r);
    if (!rc && json) *doc = cli_json_attach(*doc, "uncertainty", deap_uq_result_to_json(d, r));
    else if (!rc) cli_uq_print(stdout, d, r);
    if (!rc && keep) keep->res = r, r = NULL;
  } else if (!rc && !json) {
    printf("\nNo uncertainty: the parameter file carries no covariance or standard errors.\n");
  }
  if (rc && rc != CLI_ESIM) cli_print_error(&err);
  free(d);
  free(r);
  return rc ? CLI_ESIM : 0;
}

static const cli_opt sweep_opts[] = {
    {.type = CLI_OPT_GROUP, .group = cli_opts_help},
    {.type = CLI_OPT_CHOICE, .id = S_KIND, .name = "--kind", .arg = "prestretch|area|frequency",
     .choices = "prestretch|area|frequency", .accept = accept_kind},
    {.type = CLI_OPT_INPUT, .id = S_SCENE, .name = "--scene", .arg = "S.json",
     .help = "base scene (default: the paper's design scene)"},
    {.type = CLI_OPT_OUTPUT, .id = CLI_ID_OUTPUT, .name = "--output", .alias = "-o",
     .arg = "OUT.csv|OUT.json", .left = "-o OUT.csv|OUT.json",
     .help = "output file (default: CSV on stdout)"},
    {.type = CLI_OPT_FLAG, .id = S_FULL, .name = "--full",
     .help = "the complete model for every point"},
    {.type = CLI_OPT_DIR, .id = CLI_ID_PLOT, .name = "--plot", .arg = "DIR",
     .help = "the sweep's figure (PNG, SVG) and DIR/index.html: the\n"
             "operating area with each limit's boundary and the scene's\n"
             "point, energy against pre-stretch, or power against frequency"},
    {.type = CLI_OPT_FLAG, .id = CLI_ID_FORCE, .name = "--force", .flags = CLI_OPT_FORCE,
     .help = "overwrite OUT and the figures"},
    {.type = CLI_OPT_END},
};

const cli_opt_table cli_sweep_table = {
    .command = "sweep", .help_cmd = "sweep", .width = 22, .opts = sweep_opts,
    .usage =
        "Usage: deapfit sweep PARAMS.json --kind prestretch|area|frequency [options]\n"
        "  prestretch: energy vs lp, stretched to the rupture limit at the breakdown field\n"
        "              (paper figure 5); area: margins of every limit over (lp, lact) (figure 4);\n"
        "  frequency:  power vs frequency 0.1-100 Hz.\n"};

int deap_cli_load_material(const char *path, deap_material *mat) {
  deap_params *p = malloc(sizeof *p);
  if (!p) return cli_out_of_memory();
  deap_error err;
  deap_error_clear(&err);
  int rc = deap_params_read(path, p, &err);
  deap_param_dist *d = rc ? NULL : malloc(sizeof *d);
  if (!rc && !d) {
    snprintf(err.message, sizeof err.message, "out of memory");
    rc = err.code = DEAP_ENOMEM;
  }
  /* its covariances too, before any work: a bad "covariance_bootstrap" is bad input (exit 3) */
  if (!rc) rc = deap_uq_dist_read(path, d, &err);
  free(d);
  if (rc) {
    cli_print_error(&err);
    free(p);
    return CLI_EINPUT;
  }
  *mat = p->material;
  free(p);
  return CLI_OK;
}

int deap_cli_load_scene(const char *path, deap_scene *s) {
  if (!path) {
    deap_scene_default(s);
    return CLI_OK;
  }
  deap_error err;
  deap_error_clear(&err);
  if (deap_scene_read(path, NULL, s, &err)) {
    cli_print_error(&err);
    return CLI_EINPUT;
  }
  return CLI_OK;
}

static void print_energy(FILE *out, const char *what, double J) {
  const double a = fabs(J);
  if (!isfinite(J)) fprintf(out, "  %-26s n/a\n", what);
  else if (a >= 1e-1 || a == 0) fprintf(out, "  %-26s %.6g J\n", what, J);
  else if (a >= 1e-4) fprintf(out, "  %-26s %.6g mJ\n", what, J * 1e3);
  else if (a >= 1e-7) fprintf(out, "  %-26s %.6g uJ\n", what, J * 1e6);
  else fprintf(out, "  %-26s %.6g nJ\n", what, J * 1e9);
}

void deap_cli_print_sim_report(FILE *out, const deap_scene *s, const deap_sim_result *r) {
  fprintf(out, "Generator cycle: %s (%s, %s boundary, %s actuation)\n", s->name,
          deap_cycle_name(s->cycle), deap_boundary_name(s->boundary),
          deap_actuation_name(s->actuation));
  fprintf(out, "  film: %.4g mm side x %.4g um at lp = %.4g (reference %.4g mm x %.4g mm), "
               "er = %.3g\n",
          s->side_m * s->prestretch * 1e3, s->thickness_m / (s->prestretch * s->prestretch) * 1e6,
          s->prestretch, s->side_m * 1e3, s->thickness_m * 1e3, s->permittivity);
  if (s->actuation == DEAP_ACTUATION_ELECTRICAL)
    fprintf(out, "  actuation %.4g V, harvesting %.4g V, %.4g Hz\n", s->actuation_voltage_V,
            s->voltage_V, s->frequency_Hz);
  else
    fprintf(out, "  lact = %.4g (lmax = %.4g), poling %.4g V (%.4g MV/m at lmax), %.4g Hz\n",
            s->stretch_act, deap_scene_lmax(s), s->voltage_V,
            s->voltage_V * deap_scene_lmax(s) * deap_scene_lmax(s) / s->thickness_m / 1e6,
            s->frequency_Hz);
  fprintf(out, "Cycle%s:\n", r->completed ? "" : " (stopped early)");
  fprintf(out, "  %-26s %.6g .. %.6g\n", "stretch min .. max", r->stretch_min, r->stretch_max);
  fprintf(out, "  %-26s %.6g pF\n", "Cmax (start of active)", r->capacitance_max_F * 1e12);
  if (r->energy_step_J != 0)
    fprintf(out, "  %-26s %.6g pF (after the voltage step's jump; it converts %.4g uJ)\n",
            "C at plateau start", r->capacitance_plateau_start_F * 1e12, r->energy_step_J * 1e6);
  fprintf(out, "  %-26s %.6g pF\n", "Cmin (end of active)", r->capacitance_min_F * 1e12);
  fprintf(out, "  %-26s %.6g nC\n", "charge moved", r->charge_moved_C * 1e9);
  print_energy(out, "energy converted", r->energy_converted_J);
  if (r->actuation_J != 0) print_energy(out, "actuation (elec->mech)", r->actuation_J);
  print_energy(out, "losses (leak + series)", r->losses_J);
  print_energy(out, "energy harvested (net)", r->energy_harvested_J);
  print_energy(out, "paper convention", r->energy_paper_convention_J);
  fprintf(out, "  %-26s 1/2 (Cmax - C(lp)) V^2, the active phase taken to end at lp\n", "");
  fprintf(out, "  %-26s %.6g J/kg (film mass %.4g mg)\n", "energy density (net)",
          r->energy_density_J_per_kg, r->mass_for_density_kg * 1e6);
  fprintf(out, "  %-26s %.6g mW at %.4g Hz\n", "power (net)", r->power_W * 1e3, 1 / r->period_s);
  if (!r->energy_valid)
    fprintf(out, "  NOT AN OPERATING POINT: %s; the energies above are not a prediction\n",
            r->completed ? "a limit was crossed during the cycle" : "the cycle did not complete");
  print_energy(out, "mechanical work in", r->work_in_J);
  print_energy(out, "viscous dissipation", r->dissipated_J);
  print_energy(out, "snap loss (jumps)", r->snap_loss_J);
  print_energy(out, "energy balance residual", r->energy_balance_residual_J);
  if (r->range_checked)
    fprintf(out, "  %-26s %s\n", "model range", r->range_note);
  fprintf(out, "Limits (margin = 1 - value/limit, min over the cycle):\n");
  for (int i = 0; i < DEAP_N_LIMITS; i++) {
    if (isnan(r->margin[i])) fprintf(out, "  %-26s n/a\n", deap_limit_name(i));
    else if (i == DEAP_LIMIT_PULL_IN && r->pull_in_margin_kind == 2)
      fprintf(out, "  %-26s %.4g (stiffness ratio, scales as V^2; as a voltage margin %.4g)%s\n",
              deap_limit_name(i), r->margin[i], 1 - sqrt(fmax(1 - r->margin[i], 0)),
              isnan(r->limit_time_s[i]) ? "" : "  CROSSED");
    else if (isnan(r->limit_time_s[i])) fprintf(out, "  %-26s %.4g\n", deap_limit_name(i), r->margin[i]);
    else fprintf(out, "  %-26s %.4g  CROSSED at t = %.4g s\n", deap_limit_name(i), r->margin[i],
                 r->limit_time_s[i]);
  }
  fprintf(out, "  %-26s %s\n", "first limit crossed", deap_limit_name(r->first_limit));
  if (isfinite(r->pull_in_stretch))
    fprintf(out, "  %-26s stretch %.6g at %.6g V\n", "pull-in (voltage control)",
            r->pull_in_stretch, r->pull_in_voltage_V);
  else
    fprintf(out, "  %-26s none up to stretch %.4g\n", "pull-in (voltage control)",
            r->pull_in_search_max_stretch);
  if (isfinite(r->long_term_voltage_V)) {
    if (isfinite(r->long_term_stretch))
      fprintf(out, "  %-26s %.4g V held: stretch %.4g, margins rupture %.3g, breakdown %.3g%s\n",
              "long term (g_inf law)", r->long_term_voltage_V, r->long_term_stretch,
              r->long_term_margin[DEAP_LIMIT_RUPTURE], r->long_term_margin[DEAP_LIMIT_BREAKDOWN],
              r->long_term_limit >= 0 ? "  CROSSED" : "");
    else
      fprintf(out, "  %-26s %.4g V held: no equilibrium, creeps through pull-in\n",
              "long term (g_inf law)", r->long_term_voltage_V);
    if (r->long_term_limit >= 0)
      fprintf(out, "  %-26s creep to %s within a few %.3g s (the slowest relaxation time)\n", "",
              deap_limit_name(r->long_term_limit), r->long_term_time_s);
  }
  fprintf(out, "Fidelity: %s, %s%s, %d Prony term(s) integrated\n",
          r->full ? "full model" : "reduced to what the scene needs",
          r->quasi_static ? "quasi-static" : "dynamic, integrator ",
          r->quasi_static ? "" : (r->integrator ? r->integrator : "?"), r->n_prony_kept);
  for (size_t i = 0; i < r->n_items; i++)
    fprintf(out, "  %-12s %-18s ratio %-10.3g bound %.3g J\n", r->items[i].name,
            r->items[i].action, r->items[i].ratio, r->items[i].bound_J);
  if (r->energy_valid)
    fprintf(out, "  error bound on energy: %.3g J (%.3g%% of the energy converted)\n",
            r->error_bound_J,
            r->energy_converted_J != 0 ? 100 * r->error_bound_J / fabs(r->energy_converted_J) : 0);
  else
    fprintf(out, "  error bound on energy: n/a (not an operating point)\n");
  if (r->warnings[0]) fprintf(out, "  warnings: %s\n", r->warnings);
}

/* The reported cycle's samples, collected for the trace file. */
typedef struct traj_ctx {
  deap_sim_sample *s;
  size_t n, cap;
} traj_ctx;

static int traj_collect(const deap_sim_sample *smp, void *user) {
  traj_ctx *c = user;
  if (c->n == c->cap) {
    size_t cap = c->cap ? 2 * c->cap : 1024;
    deap_sim_sample *g = realloc(c->s, cap * sizeof *g);
    if (!g) return 1; /* stops the run: DEAP_ESTOPPED */
    c->s = g, c->cap = cap;
  }
  c->s[c->n++] = *smp;
  return 0;
}

/* The collected cycle as a bench trace file (deap_trace_from_sim; measure reads it). */
static int traj_write(const char *path, int force, const traj_ctx *c) {
  deap_trace tr;
  deap_error err;
  int rc = deap_trace_from_sim(c->s, c->n, &tr, &err);
  if (!rc) rc = deap_trace_write_csv(path, &tr, force, &err);
  deap_trace_free(&tr);
  if (rc) cli_print_error(&err);
  return rc ? CLI_EOUTPUT : CLI_OK;
}

/* --trajectory-rate HZ: samples per phase for at least HZ in the longest phase. */
static int traj_rate(const deap_scene *s, double hz, deap_sim_options *o) {
  double longest = 0;
  for (int i = 0; i < 3; i++) longest = fmax(longest, s->phase_fraction[i] / s->frequency_Hz);
  double n = ceil(hz * longest);
  if (!(n <= 1e6)) {
    fprintf(stderr, "deapfit: --trajectory-rate %g Hz gives %.3g samples in a %.4g s phase: "
                    "expected at most 1e6\n", hz, n, longest);
    return CLI_EUSAGE;
  }
  if (n > o->samples_per_phase) o->samples_per_phase = (int)n;
  /* a quasi-static run samples once per time step: as many steps as samples (issue 23) */
  if (n > o->qs_steps) o->qs_steps = (int)n;
  return CLI_OK;
}

/* The options and positional arguments of `deapfit simulate`. */
typedef struct sim_args {
  const char *pos[2]; /* parameter file, scene file (NULL: the default scene) */
  int npos, json, force, no_uq;
  const char *traj, *plot_dir;
  double traj_hz;
  deap_sim_options o;
  deap_uq_options uo;
  int many;                /* --cycles given: deap_simulate_cycles */
  deap_cycles_options co;
} sim_args;

static int sim_opt(void *ctx, const cli_opt *o, const cli_opt_value *v) {
  static const deap_dynamics dynamics[] = {DEAP_DYNAMICS_AUTO, DEAP_DYNAMICS_QUASI_STATIC,
                                           DEAP_DYNAMICS_DYNAMIC};
  sim_args *a = ctx;
  if (!o) {
    if (a->npos >= 2)
      return cli_opt_error(&cli_simulate_table, "unexpected argument '%s' (see deapfit help "
                                                "simulate)", v->text);
    a->pos[a->npos++] = v->text;
    return 0;
  }
  switch (o->id) {
  case CLI_ID_JSON: a->json = 1; break;
  case S_FULL: a->o.full = 1; break;
  case CLI_ID_FORCE: a->force = 1; break;
  case S_TRAJECTORY: a->traj = v->text; break;
  case S_TRAJECTORY_RATE: a->traj_hz = v->number; break;
  case CLI_ID_PLOT: a->plot_dir = v->text; break;
  case S_INTEGRATOR: a->o.integrator = v->text; break;
  case S_DYNAMICS: a->o.dynamics = dynamics[v->choice]; break;
  case S_RTOL:
    if (!(v->number < 1)) return cli_opt_bad(&cli_simulate_table, o, v->text, "a relative tolerance in (0, 1)");
    a->o.rtol = v->number;
    break;
  case CLI_ID_SAMPLES:
    if (v->count == 1)
      return cli_opt_bad(&cli_simulate_table, o, v->text,
                         "0 (delta method only) or 2 to 1000000 Monte Carlo samples");
    a->uo.n_samples = (int)v->count;
    break;
  case CLI_ID_SEED: a->uo.seed = (unsigned long)v->count; break;
  case CLI_ID_NO_UNCERTAINTY: a->no_uq = 1; break;
  case S_CYCLES:
    a->many = 1;
    a->co.steady = v->count < 0; /* the word "steady" */
    if (v->count > 0) a->co.cycles = v->count;
    break;
  case S_CYCLE_TOL:
    if (!(v->number < 1)) return cli_opt_bad(&cli_simulate_table, o, v->text, "a relative tolerance in (0, 1)");
    a->co.tol = v->number;
    break;
  default: break;
  }
  return 0;
}

/* The "Cycles" section of the text report (--cycles). */
static void print_cycles(FILE *out, const deap_sim_result *f, const deap_sim_result *l,
                         const deap_cycles_summary *c, int sought) {
  fprintf(out, "Cycles (%s):\n", c->method == 0 ? "periodic solve" : "integrated one by one");
  if (!sought)
    fprintf(out, "  %-26s not sought: %ld cycles from rest, the last reported above\n",
            "steady state", c->count);
  else if (c->steady && c->method == 0)
    fprintf(out, "  %-26s periodic after %ld cycles (state and energies per cycle within %.3g; "
                 "the slowest relaxation time, %.4g s, alone predicts %ld)\n", "steady state",
            c->count, c->tol, c->slowest_tau_s, c->count_slowest);
  else if (c->steady)
    fprintf(out, "  %-26s periodic after %ld integrated cycles (state and energies per cycle "
                 "within %.3g)\n", "steady state", c->count, c->tol);
  else if (c->method == 1 && c->limit >= 0 && c->limit_cycle == c->count)
    fprintf(out, "  %-26s not reached: the periodic solve did not converge, and the cycles "
                 "integrated from rest cross a limit in cycle %ld (reported above)\n",
            "steady state", c->count);
  else
    fprintf(out, "  %-26s none found within %ld cycles (tolerance %.3g)\n", "steady state",
            c->count, c->tol);
  print_energy(out, "energy harvested, first", f->energy_harvested_J);
  print_energy(out, c->steady ? "energy harvested, steady" : "energy harvested, last",
               l->energy_harvested_J);
  print_energy(out, "converted first / last", f->energy_converted_J);
  print_energy(out, "", l->energy_converted_J);
  print_energy(out, "dissipated first / last", f->dissipated_J);
  print_energy(out, "", l->dissipated_J);
  fprintf(out, "  %-26s %.6g (first) -> %.6g, creep %.3g per cycle\n", "mean stretch",
          c->stretch_mean_first, c->stretch_mean_last, c->creep_per_cycle);
  if (c->limit >= 0)
    fprintf(out, "  %-26s %s in cycle %ld, t = %.4g s%s\n", "limit reached",
            deap_limit_name(c->limit), c->limit_cycle, c->time_to_limit_s,
            c->limit_extrapolated ? " (the creep extrapolated linearly)" : "");
  else
    fprintf(out, "  %-26s none\n", "limit reached");
  fprintf(out, "  %-26s %d cycles run by the solver\n", "cost", c->iterations);
}

/* The report on stdout (JSON or text), with the uncertainty unless --no-uncertainty. */
static int sim_print(const sim_args *a, const deap_scene *scene, const deap_sim_result *r,
                     cli_plot_uq *keep, const deap_sim_result *first,
                     const deap_cycles_summary *cyc) {
  int code = CLI_OK;
  deap_uq_options uo = a->uo;
  uo.sim = a->o;
  uo.sim.trajectory = NULL;
  uo.sim.user_data = NULL;
  if (a->json) {
    char *text = deap_sim_result_to_json(scene, r);
    if (text && cyc) text = cli_json_attach(text, "cycles", deap_cycles_to_json(first, r, cyc));
    if (text && !a->no_uq && sim_uncertainty(a->pos[0], scene, &uo, 1, &text, keep))
      code = CLI_ESIM;
    if (text) {
      puts(text);
      free(text);
    }
  } else {
    deap_cli_print_sim_report(stdout, scene, r);
    if (cyc) print_cycles(stdout, first, r, cyc, a->co.steady);
    if (cyc && !a->no_uq)
      printf("\nThe uncertainty below is of the cycle from rest.\n");
    if (!a->no_uq && sim_uncertainty(a->pos[0], scene, &uo, 0, NULL, keep)) code = CLI_ESIM;
  }
  return code;
}

/* --plot DIR: the cycle, the sweeps and the energy distribution. */
static int sim_plot(const sim_args *a, const deap_material *mat, const deap_scene *scene,
                    const cli_plot_uq *keep) {
  cli_plot *pl = cli_plot_open(a->plot_dir, a->force, "deapfit simulate: generator cycle");
  if (pl)
    cli_plot_note(pl, "parameters: %s; scene: %s", a->pos[0], a->pos[1] ? a->pos[1] : "default");
  cli_plot_cycle(pl, mat, scene, &a->o);
  cli_plot_sweeps(pl, mat, scene);
  cli_plot_energy(pl, keep->res, keep->samples);
  return cli_plot_close(pl);
}

int deap_cli_simulate(int argc, char **argv) {
  sim_args a = {.o = deap_sim_default_options(), .uo = deap_uq_default_options(),
                .co = deap_cycles_default_options()};
  cli_plot_uq keep = {0};
  int rc = cli_opt_parse(&cli_simulate_table, argc, argv, sim_opt, &a);
  if (rc) return rc == CLI_OPT_HELP_SHOWN ? CLI_OK : rc;
  if (a.npos < 1)
    return cli_opt_error(&cli_simulate_table, "give PARAMS.json (see deapfit help simulate)");
  deap_material mat;
  deap_scene scene;
  rc = deap_cli_load_material(a.pos[0], &mat);
  if (rc) return rc;
  rc = deap_cli_load_scene(a.pos[1], &scene);
  if (rc) return rc;
  deap_error err;
  deap_error_clear(&err);
  traj_ctx tc = {0};
  if (a.traj) {
    if (deap_output_check(a.traj, a.force, &err)) {
      cli_print_error(&err);
      return CLI_EOUTPUT;
    }
    if (a.traj_hz > 0 && (rc = traj_rate(&scene, a.traj_hz, &a.o))) return rc;
    a.o.trajectory = traj_collect;
    a.o.user_data = &tc;
  }
  deap_sim_result *r = calloc(1, sizeof *r);
  if (!r) return cli_out_of_memory();
  deap_sim_result *first = a.many ? calloc(1, sizeof *first) : NULL;
  deap_cycles_summary cyc;
  if (a.many && !first) {
    free(r);
    return cli_out_of_memory();
  }
  const int srun = a.many ? deap_simulate_cycles(&mat, &scene, &a.o, &a.co, first, r, &cyc, &err)
                          : deap_simulate(&mat, &scene, &a.o, r, &err);
  int code = CLI_OK;
  if (srun == DEAP_EUNSTABLE) {
    /* A physical limit is a result, not a failure: the report names it (completed = false). */
    char buf[2048];
    fprintf(stderr, "deapfit: warning: cycle stopped: %s\n", deap_error_format(&err, buf, sizeof buf));
  } else if (srun != DEAP_OK) {
    cli_print_error(&err);
    code = srun == DEAP_ESCENE ? CLI_EINPUT : CLI_ESIM;
  }
  if (a.traj && (srun == DEAP_OK || srun == DEAP_EUNSTABLE)) {
    int wc = traj_write(a.traj, a.force, &tc);
    if (wc) code = wc;
  }
  free(tc.s);
  if (srun == DEAP_OK || srun == DEAP_EUNSTABLE) {
    /* the tested range goes with the cycle whatever the options (issue 23) */
    deap_param_dist *dist = malloc(sizeof *dist);
    deap_error derr;
    if (dist && deap_uq_dist_read(a.pos[0], dist, &derr) == 0)
      deap_uq_check_range(dist, &scene, r, NULL);
    free(dist);
    const int pc = sim_print(&a, &scene, r, a.plot_dir ? &keep : NULL, first,
                             a.many && srun == DEAP_OK ? &cyc : NULL);
    if (pc) code = pc;
  }
  if (a.plot_dir && code == CLI_OK) code = sim_plot(&a, &mat, &scene, &keep);
  cli_plot_uq_free(&keep);
  free(first);
  free(r);
  return code;
}

typedef struct sweep_args {
  const char *params, *scene_path, *outp, *kind_s, *plot_dir;
  int force;
  deap_sweep_options so;
} sweep_args;

static int sweep_opt(void *ctx, const cli_opt *o, const cli_opt_value *v) {
  sweep_args *a = ctx;
  if (!o) {
    if (a->params)
      return cli_opt_error(&cli_sweep_table, "unexpected argument '%s' (see deapfit help sweep)",
                           v->text);
    a->params = v->text;
    return 0;
  }
  switch (o->id) {
  case S_KIND: a->kind_s = v->text; break;
  case S_SCENE: a->scene_path = v->text; break;
  case CLI_ID_OUTPUT: a->outp = v->text; break;
  case CLI_ID_PLOT: a->plot_dir = v->text; break;
  case CLI_ID_FORCE: a->force = 1; break;
  case S_FULL: a->so.sim.full = 1; break;
  default: break;
  }
  return 0;
}

int deap_cli_sweep(int argc, char **argv) {
  sweep_args a = {.outp = "-", .so = deap_sweep_default_options()};
  const int prc = cli_opt_parse(&cli_sweep_table, argc, argv, sweep_opt, &a);
  if (prc) return prc == CLI_OPT_HELP_SHOWN ? CLI_OK : prc;
  deap_sweep_kind kind;
  if (!a.params || !a.kind_s || deap_sweep_parse(a.kind_s, &kind))
    return cli_opt_error(&cli_sweep_table, "give PARAMS.json and --kind prestretch|area|frequency "
                                           "(see deapfit help sweep)");
  const char *params = a.params, *scene_path = a.scene_path, *outp = a.outp, *plot_dir = a.plot_dir;
  const char *kind_s = a.kind_s;
  const int force = a.force;
  deap_sweep_options so = a.so;
  deap_material mat;
  deap_scene scene;
  int rc = deap_cli_load_material(params, &mat);
  if (rc) return rc;
  rc = deap_cli_load_scene(scene_path, &scene);
  if (rc) return rc;
  deap_error err;
  deap_error_clear(&err);
  deap_table t;
  if (deap_sweep(&mat, &scene, kind, &so, &t, &err)) {
    cli_print_error(&err);
    return CLI_ESIM;
  }
  rc = deap_table_write(outp, &t, 0, force, &err);
  if (rc) {
    deap_table_free(&t);
    cli_print_error(&err);
    return CLI_EOUTPUT;
  }
  if (plot_dir) {
    cli_plot *pl = cli_plot_open(plot_dir, force, "deapfit sweep");
    if (pl) cli_plot_note(pl, "parameters: %s; scene: %s; sweep: %s", params,
                          scene_path ? scene_path : "default", kind_s);
    cli_plot_sweep_table(pl, kind, &t, &scene);
    rc = cli_plot_close(pl);
  }
  deap_table_free(&t);
  return rc;
}
