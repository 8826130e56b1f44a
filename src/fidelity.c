/* Scene fidelity (model.md section 4): which physics a scene needs, what is dropped or folded,
 * and the error bound each reduction causes. Then deap_simulate, which plans, runs, bounds and,
 * when a bound is too large for the requested tolerance, keeps that term and runs again.
 *
 * Time-scale rules (thresholds are ratios of time scales):
 *  - inertia: dropped (quasi-static) when the natural period of the moving mass on the film's
 *    instantaneous stiffness at lmax is below INERTIA_RATIO of the shortest phase;
 *  - Prony term k: relaxed (h_k = 0) when tau_k < RELAXED_RATIO * shortest phase; frozen
 *    (h_k = g_k (Pe - Pe(lp)), folded into the elastic branch) when tau_k > FROZEN_RATIO * the
 *    simulated time; else kept;
 *  - leakage: at constant voltage its loss is a cheap quadrature and always kept; at constant
 *    charge it is dropped when the time under voltage is below LEAK_RATIO * Rp C;
 *  - gravity: the weight m g is dropped when below GRAVITY_RATIO of the elastic edge force at lp.
 *
 * Bounds. Each reduction is an edge-force error dF (N) bounded from the run's own trajectory:
 *  relaxed term: |h_k| <= g_k tau_k sup|dPe/dt| (from dh/dt = -h/tau + g dPe/dt, h(0) = 0);
 *  frozen term:  |h_k - g_k (Pe - Pe(lp))| <= g_k (t/tau_k) sup|Pe - Pe(lp)| over time t;
 *  inertia:      m L0 sup|l''|, plus, where a voltage step under force control makes the
 *                quasi-static film jump by dl, an undamped ringing of amplitude dl about the new
 *                equilibrium (conversion error <= 2 dl (V^2/2) C'(l));  gravity: m g;  leakage at constant charge: 2 (t_on / Rp C) F_es.
 * The force error moves a force-controlled equilibrium by dF / K (K the long-term stiffness of
 * the balance), which changes the conversion by (V^2/2) C'(l) dF / K; the bound takes the sup of
 * that sensitivity over the force-controlled samples and a safety factor 2. Work and dissipation
 * bounds add dF * 2 L0 * (total variation of the stretch). The "numerical" item is the
 * quasi-static time-step error (difference with half the steps) or the ODE tolerance. */
#include "deapfit/sim.h"
#include "internal.h"
#include "sim_internal.h"

#include <math.h>
#include <stdio.h>
#include <string.h>

#ifndef M_PI
#define M_PI 3.14159265358979323846
#endif

#define INERTIA_RATIO 0.02
#define RELAXED_RATIO 1e-3
#define FROZEN_RATIO 1e3
#define LEAK_RATIO 1e-4
#define GRAVITY_RATIO 1e-6
#define SAFETY 2.0

static double pe_biax(const deap_material *mat, double l, double *dpe) {
  const double C[3] = {mat->C10, mat->C20, mat->C30};
  return deap_yeoh_stress(DEAP_MODE_EQUIBIAXIAL, C, l, NULL, dpe);
}

static double shortest_phase(const deap_scene *s) {
  double t = INFINITY;
  for (int i = 0; i < 3; i++) t = fmin(t, s->phase_fraction[i] / s->frequency_Hz);
  return t;
}

static double natural_period(const deap_material *mat, const deap_scene *s) {
  const double M = deap_scene_moving_mass(s) * s->side_m;
  const double l = s->actuation == DEAP_ACTUATION_MECHANICAL ? deap_scene_lmax(s) : s->prestretch;
  const double K = deap__sim_stiffness_instant(mat, s, l);
  return (M > 0 && K > 0) ? 2 * 3.14159265358979323846 * sqrt(M / K) : 0;
}

static double leakage_time(const deap_scene *s) {
  /* Rp C: with a resistivity it is rho_e e0 er at any stretch; with a fixed Rp the smallest C
   * (at lp) gives the shortest. */
  if (isfinite(s->resistivity_ohm_m))
    return s->resistivity_ohm_m * DEAP_EPSILON0 * s->permittivity;
  if (isfinite(s->film_resistance_ohm))
    return s->film_resistance_ohm * deap_scene_capacitance(s, s->prestretch);
  return INFINITY;
}

/* Damping the fit cannot see. A relaxation test resolves nothing faster than its first time
 * point; its fit's fastest term sits there (model.md section 2). When the film's natural angular
 * frequency w is far above 1 / (fastest tau) (w tau_fast > UNSEEN_RATIO) the Prony series says
 * nothing about the loss at w, and its own loss there (~ g / (w tau)) is an artefact. The loss
 * tangent is then taken from the shortest times the fit does describe: a power-law relaxation
 * G ~ t^-n has tan delta = tan(n pi / 2) at every frequency (the Nutting / Scott-Blair form), and
 * n is the fit's log-slope -d ln G / d ln t over [tau_fast, 5 tau_fast] (the shared VHB 4910
 * files: n 0.24-0.28 over 1-5 s in the data, tan delta about 0.4; issue 23). n is clamped to
 * [0, 0.9]. A material's loss_factor (a frequency test) is taken instead when given (slope
 * NAN). Returns the loss tangent (0: no Prony term and no loss factor, nothing to estimate from;
 * -1: the natural frequency is resolved, the Prony terms' own loss stands) and the slope and
 * window. */
#define UNSEEN_RATIO 10.0
double deap__fidelity_unseen_loss(const deap_material *mat, double w, double *slope,
                                  double *t_from_s) {
  double tf = INFINITY;
  for (int k = 0; k < mat->n_prony; k++)
    if (mat->g[k] > 0) tf = fmin(tf, mat->tau[k]);
  if (slope) *slope = 0;
  if (t_from_s) *t_from_s = tf;
  if (isfinite(tf) && !(w * tf > UNSEEN_RATIO)) return -1;
  if (mat->loss_factor > 0) {
    if (slope) *slope = NAN; /* the material's own block: no slope estimate */
    return mat->loss_factor;
  }
  if (!isfinite(tf)) return 0;
  double G1 = deap_material_g_inf(mat), G5 = G1;
  for (int k = 0; k < mat->n_prony; k++) {
    G1 += mat->g[k] * exp(-tf / mat->tau[k]);
    G5 += mat->g[k] * exp(-5 * tf / mat->tau[k]);
  }
  double n = G5 > 0 && G1 > 0 ? log(G1 / G5) / log(5.0) : 0.9;
  n = fmin(fmax(n, 0), 0.9);
  if (slope) *slope = n;
  return tan(n * M_PI / 2);
}

/* Amplitude decay rate zeta * omega_n (1/s) of the film ringing at its natural frequency, from
 * the Prony terms the plan integrates: each Maxwell branch g_k, tau_k adds a storage
 * g_k (w tau)^2 / (1 + (w tau)^2) and a loss g_k w tau / (1 + (w tau)^2) to the relative
 * stiffness (folded frozen terms store, relaxed ones add nothing); zeta = loss / (2 storage).
 * Where the natural frequency lies beyond what the fit resolves, the loss tangent of
 * deap__fidelity_unseen_loss when it damps more: zeta = tan delta / 2. */
static double ring_decay_rate(const deap_material *mat, const sim_plan *plan, const deap_scene *s) {
  const double Tn = natural_period(mat, s);
  if (!(Tn > 0)) return 0;
  const double w = 2 * 3.14159265358979323846 / Tn;
  double store = deap_material_g_inf(mat), loss = 0;
  for (int k = 0; k < mat->n_prony; k++) {
    const double wt = w * mat->tau[k];
    if (plan->prony_action[k] == PRONY_KEEP) {
      store += mat->g[k] * wt * wt / (1 + wt * wt);
      loss += mat->g[k] * wt / (1 + wt * wt);
    } else if (plan->prony_action[k] == PRONY_FROZEN) {
      store += mat->g[k];
    }
  }
  const double rate = store > 0 ? 0.5 * loss / store * w : 0;
  const double tan_d = deap__fidelity_unseen_loss(mat, w, NULL, NULL);
  return tan_d > 0 ? fmax(rate, 0.5 * tan_d * w) : rate;
}

void deap__fidelity_plan(const deap_material *mat, const deap_scene *s,
                         const deap_sim_options *o, sim_plan *plan) {
  memset(plan, 0, sizeof *plan);
  const double M = deap_scene_moving_mass(s);
  if (o->full) {
    plan->inertia = M > 0;
    plan->leakage = 1;
    plan->gravity = 1;
    return; /* every Prony term kept (PRONY_KEEP = 0) */
  }
  const deap_dynamics dyn = o->dynamics != DEAP_DYNAMICS_AUTO ? o->dynamics : s->dynamics;
  const double Tmin = shortest_phase(s);
  if (dyn == DEAP_DYNAMICS_QUASI_STATIC) plan->inertia = 0;
  else if (dyn == DEAP_DYNAMICS_DYNAMIC) plan->inertia = M > 0;
  else plan->inertia = M > 0 && natural_period(mat, s) >= INERTIA_RATIO * Tmin;
  const double t_total = (o->cycles > 0 ? o->cycles : 1) / s->frequency_Hz;
  for (int k = 0; k < mat->n_prony; k++) {
    if (mat->tau[k] < RELAXED_RATIO * Tmin) plan->prony_action[k] = PRONY_RELAXED;
    else if (mat->tau[k] > FROZEN_RATIO * t_total) plan->prony_action[k] = PRONY_FROZEN;
    else plan->prony_action[k] = PRONY_KEEP;
  }
  const double t_on = s->phase_fraction[1] / s->frequency_Hz;
  plan->leakage = s->cycle == DEAP_CYCLE_CONSTANT_VOLTAGE || t_on >= LEAK_RATIO * leakage_time(s);
  const double F_lp = s->side_m * s->thickness_m * fabs(pe_biax(mat, fmax(s->prestretch, 1.01), NULL));
  plan->gravity = M * s->gravity_m_per_s2 >= GRAVITY_RATIO * F_lp;
}

static deap_fidelity_item *add_item(deap_sim_result *r, const char *name, const char *action,
                                    double ratio, double dF, double bound) {
  if (r->n_items >= DEAP_MAX_FIDELITY_ITEMS) return NULL;
  deap_fidelity_item *it = &r->items[r->n_items++];
  deap__strlcpy(it->name, name, sizeof it->name);
  deap__strlcpy(it->action, action, sizeof it->action);
  it->ratio = ratio;
  it->force_error_N = dF;
  it->bound_J = bound;
  return it;
}

int deap__fidelity_bounds(const deap_material *mat, const deap_scene *s,
                          const deap_sim_options *o, const sim_plan *plan, const sim_model *m,
                          const sim_stats *st, deap_sim_result *r, sim_plan *up) {
  *up = *plan;
  r->n_items = 0;
  r->error_bound_J = 0;
  r->work_error_bound_J = 0;
  const double tol_E = o->fidelity_tol * fmax(fabs(r->energy_converted_J), 1e-300);
  const double Tmin = shortest_phase(s);
  const double t_total = (o->cycles > 0 ? o->cycles : 1) / s->frequency_Hz;
  const double LH = m->L0 * m->H0;
  const double nfilm = m->frame ? 2.0 : 1.0;
  const double work_lever = 2 * m->L0 * st->tv_stretch;
  int n_up = 0;
#define ACCOUNT(dF, extra)                                                                      \
  do {                                                                                          \
    const double bc_ = SAFETY * ((dF) * st->sens_conv + (extra));                               \
    const double bw_ = SAFETY * (dF) * work_lever + bc_;                                        \
    bound_c = bc_;                                                                              \
    r->error_bound_J += bc_;                                                                    \
    r->work_error_bound_J += bw_;                                                               \
  } while (0)
  double bound_c;

  /* inertia */
  const double Tn = natural_period(mat, s);
  if (plan->inertia || deap_scene_moving_mass(s) <= 0) {
    add_item(r, "inertia", plan->inertia ? "kept" : "none", Tn / Tmin, 0, 0);
  } else {
    const double dF = deap_scene_moving_mass(s) * m->L0 * st->sup_acc;
    ACCOUNT(dF, 0.0);
    /* a jump left ringing: at constant voltage the conversion over the phase depends on its end
     * points only, so the ringing changes it by what is left of the amplitude at the end */
    const double rate = ring_decay_rate(mat, plan, s);
    double ring = 0;
    for (int p = 0; p < 3; p++) ring += st->jump_conv_J[p] * exp(-rate * st->jump_time_s[p]);
    bound_c += ring;
    r->error_bound_J += ring;
    r->work_error_bound_J += ring;
    add_item(r, "inertia", "dropped", Tn / Tmin, dF, bound_c);
    if (!o->full && bound_c > tol_E && o->dynamics != DEAP_DYNAMICS_QUASI_STATIC) {
      up->inertia = 1;
      n_up++;
    }
  }
  /* Prony terms */
  for (int k = 0; k < mat->n_prony; k++) {
    char name[32];
    snprintf(name, sizeof name, "prony_%d", k + 1);
    const int act = plan->prony_action[k];
    if (act == PRONY_KEEP) {
      add_item(r, name, "kept", mat->tau[k] / Tmin, 0, 0);
      continue;
    }
    double dF, ratio;
    if (act == PRONY_RELAXED) {
      ratio = mat->tau[k] / Tmin;
      dF = nfilm * LH * mat->g[k] * mat->tau[k] * st->sup_rate_Pe;
    } else {
      ratio = mat->tau[k] / t_total;
      dF = nfilm * LH * mat->g[k] * (t_total / mat->tau[k]) * st->sup_dPe;
    }
    ACCOUNT(dF, 0.0);
    add_item(r, name, act == PRONY_RELAXED ? "folded-relaxed" : "folded-frozen", ratio, dF,
             bound_c);
    if (bound_c > tol_E) {
      up->prony_action[k] = PRONY_KEEP;
      n_up++;
    }
  }
  /* leakage */
  const double tl = leakage_time(s);
  if (isfinite(tl)) {
    const double ratio = st->time_on / tl;
    if (plan->leakage) {
      add_item(r, "leakage", "kept", ratio, 0, 0);
    } else {
      const double eps = ratio;
      const double dF = 2 * eps * st->fes_max;
      const double Cmax = r->capacitance_max_F;
      const double direct = 2 * eps * fabs(r->energy_converted_J) +
                            r->voltage_max_V * r->voltage_max_V * Cmax * ratio;
      ACCOUNT(dF, direct);
      add_item(r, "leakage", "dropped", ratio, dF, bound_c);
      if (bound_c > tol_E) {
        up->leakage = 1;
        n_up++;
      }
    }
  }
  /* gravity */
  if (s->gravity_m_per_s2 > 0) {
    const double mg = deap_scene_moving_mass(s) * s->gravity_m_per_s2;
    if (plan->gravity) {
      add_item(r, "gravity", "kept", mg / fmax(LH * fabs(pe_biax(mat, m->lp, NULL)), 1e-300), 0, 0);
    } else {
      ACCOUNT(mg, 0.0);
      add_item(r, "gravity", "dropped", mg / fmax(LH * fabs(pe_biax(mat, m->lp, NULL)), 1e-300),
               mg, bound_c);
      if (bound_c > tol_E) {
        up->gravity = 1;
        n_up++;
      }
    }
  }
#undef ACCOUNT
  return n_up;
}

/* ---------- deap_simulate ---------- */

static void add_warning(deap_sim_result *r, const char *w) {
  size_t n = strlen(r->warnings);
  if (n && n + 2 < sizeof r->warnings) {
    strncat(r->warnings, "; ", sizeof r->warnings - n - 1);
  }
  strncat(r->warnings, w, sizeof r->warnings - strlen(r->warnings) - 1);
}

/* The "numerical" item: the quasi-static time-step error (difference with half the steps) or the
 * ODE tolerance. */
/* Where the active film would have carried compression in the reported cycle: slack (its stress
 * cut at zero by the material's slack model) or, with the model "none", compressed; and where the
 * frame's annulus (which keeps its compression) did, how much. */
static void film_compression_warning(const deap_material *mat, const sim_model *m,
                                     const sim_stats *st, deap_sim_result *res) {
  char w[320];
  if (st->slack_samples > 0) {
    snprintf(w, sizeof w, "the active film went slack (slack model %s: no compression%s) at %ld "
             "samples of the reported cycle, down to stretch %.4g",
             deap_slack_name(mat->slack),
             mat->slack == DEAP_SLACK_FILM ? ", its relaxation follows its own stretch" : ", a cut",
             st->slack_samples, st->slack_stretch_min);
    add_warning(res, w);
  } else if (st->compression_min_Pa < 0) {
    snprintf(w, sizeof w, "the active film carries compression (slack model none) down to "
             "%.4g kPa nominal", st->compression_min_Pa / 1e3);
    add_warning(res, w);
  }
  if (st->frame_compression_Pa < 0) {
    const double A = m->L0 / sqrt(M_PI); /* the electrode disk's reference radius */
    snprintf(w, sizeof w, "the frame's annulus carries compression (it has no slack model: it "
             "would wrinkle there; loss of tension): down to %.4g kPa %s Cauchy stress at "
             "reference radius %.4g mm (%.4g times the electrode's), t = %.4g s of the reported "
             "cycle", st->frame_compression_Pa / 1e3, st->frame_compression_dir ? "hoop" : "radial",
             st->frame_compression_R_m * 1e3, st->frame_compression_R_m / A,
             st->frame_compression_t_s);
    add_warning(res, w);
  }
}

static void numerical_item(const deap_material *mat, const deap_scene *s, const sim_model *m,
                           const deap_sim_options *o, const deap_sim_options *quiet,
                           deap_sim_result *res) {
  /* numerical error */
  double num = 0;
  if (res->quasi_static) {
    if (m->nk > 0 || (s->cycle == DEAP_CYCLE_CONSTANT_CHARGE && isfinite(res->leakage_time_s))) {
      deap_sim_options half = *quiet;
      half.qs_steps = (o->qs_steps > 3 ? o->qs_steps : 4) / 2;
      half.buffer = NULL;
      half.buffer_len = 0;
      deap_sim_result r2;
      sim_stats st2;
      memset(&r2, 0, sizeof r2);
      if (deap__sim_run(m, mat, s, &half, 1, &r2, &st2, NULL) == DEAP_OK)
        num = fabs(r2.energy_converted_J - res->energy_converted_J) +
              fabs(r2.leakage_loss_J - res->leakage_loss_J);
    }
  } else {
    num = 100 * o->rtol * (fabs(res->energy_converted_J) + fabs(res->work_in_J) +
                          fabs(res->dissipated_J) + fabs(res->actuation_energy_J)) +
          100 * o->atol * 0.5 * res->capacitance_max_F * res->voltage_max_V * res->voltage_max_V;
  }
  add_item(res, "numerical", res->quasi_static ? "quasi-static-steps" : "ode-tolerance", 0, 0,
           num);
  res->error_bound_J += num;
  res->work_error_bound_J += num + fabs(res->energy_balance_residual_J);
}

/* Was reduction `name` of plan a undone in plan b? */
static int undone(const char *name, const sim_plan *a, const sim_plan *b) {
  if (strcmp(name, "inertia") == 0) return !a->inertia && b->inertia;
  if (strcmp(name, "leakage") == 0) return !a->leakage && b->leakage;
  if (strcmp(name, "gravity") == 0) return !a->gravity && b->gravity;
  int k;
  if (sscanf(name, "prony_%d", &k) == 1 && k >= 1 && k <= DEAP_MAX_PRONY)
    return a->prony_action[k - 1] != PRONY_KEEP && b->prony_action[k - 1] == PRONY_KEEP;
  return 0;
}

/* Mark the reductions whose bound exceeded the tolerance: "undone" when the run kept the term
 * (whatever the scene pinned), a warning when the options pinned it and it stayed. */
static void report_reductions(deap_sim_result *res, const deap_scene *s, const deap_sim_options *o,
                              const sim_plan *plan0, const sim_plan *plan,
                              const deap_fidelity_item *first, size_t n_first) {
  const double tol_E = o->fidelity_tol * fabs(res->energy_converted_J);
  char w[240];
  for (size_t i = 0; i < n_first; i++) {
    const deap_fidelity_item *f = &first[i];
    deap_fidelity_item *it = NULL;
    for (size_t j = 0; j < res->n_items; j++)
      if (strcmp(res->items[j].name, f->name) == 0) it = &res->items[j];
    if (!it) continue;
    if (res->dynamic_steps_refused > 0 && strcmp(f->name, "inertia") == 0) {
      deap__strlcpy(it->action, "over-budget", sizeof it->action);
      snprintf(w, sizeof w, "inertia: bound %.3g J over the tolerance %.3g J, but the dynamic run "
               "exceeded its budget of %ld ODE steps a cycle (natural period %.3g s): "
               "quasi-static with that bound; --dynamics dynamic runs it", it->bound_J, tol_E,
               o->dynamic_step_budget, res->natural_period_s);
      add_warning(res, w);
    } else if (undone(f->name, plan0, plan)) {
      deap__strlcpy(it->action, "undone", sizeof it->action);
      const int pinned =
          strcmp(f->name, "inertia") == 0 && s->dynamics == DEAP_DYNAMICS_QUASI_STATIC;
      snprintf(w, sizeof w, "%s: reduction%s undone, its bound %.3g J exceeds the tolerance %.3g J",
               f->name, pinned ? " pinned by the scene" : "", f->bound_J, tol_E);
      add_warning(res, w);
    } else if ((f->action[0] == 'd' || f->action[0] == 'f') && f->bound_J > tol_E &&
               strcmp(it->action, f->action) == 0 && it->bound_J > tol_E) {
      snprintf(w, sizeof w, "%s: %s as the options ask although its bound %.3g J exceeds the "
               "tolerance %.3g J", f->name, f->action, it->bound_J, tol_E);
      add_warning(res, w);
    }
  }
}

/* Run the plan `up` that keeps the reductions whose bound was too large; plan and m become the
 * plan and model of the reported run. Undoing the inertia reduction on its own (not asked by the
 * options) gets the dynamic step budget: over it, the cycle is run again quasi-static with the
 * other reductions undone, and *refused receives the steps spent. Without a budget, or with a
 * trajectory callback, the run is the reported one (with the callback). */
static int undo_reductions(const deap_material *mat, const deap_scene *s, const deap_sim_options *o,
                           sim_plan *plan, const sim_plan *up, sim_model *m, sim_stats *st,
                           deap_sim_result *res, long *refused, deap_error *err) {
  deap_sim_options run = *o;
  run.dynamic_step_budget = 0;
  const int budget = up->inertia && !plan->inertia && o->dynamic_step_budget > 0;
  if (budget) {
    run.trajectory = NULL;
    run.dynamic_step_budget = o->dynamic_step_budget;
  }
  *plan = *up;
  deap__sim_model(mat, s, plan, m);
  sim_plan dummy;
  int rc = deap__sim_run(m, mat, s, &run, !plan->inertia, res, st, err);
  if (rc == DEAP_ENOCONV && st->over_budget) {
    *refused = res->steps;
    plan->inertia = 0;
    deap__sim_model(mat, s, plan, m);
    run.dynamic_step_budget = 0;
    deap_error_clear(err);
    rc = deap__sim_run(m, mat, s, &run, 1, res, st, err);
  } else if (rc == DEAP_OK && budget && o->trajectory) {
    run = *o; /* the callback's run, the same cycle again */
    run.dynamic_step_budget = 0;
    rc = deap__sim_run(m, mat, s, &run, !plan->inertia, res, st, err);
  }
  if (rc == DEAP_OK) deap__fidelity_bounds(mat, s, o, plan, m, st, res, &dummy);
  return rc;
}

/* Damping the fit cannot see (deap__fidelity_unseen_loss), stated where it decides an answer:
 * a quasi-static run whose inertia bound covers a ringing after a voltage step names the loss it
 * took; a dynamic run of such a step is undamped at the natural frequency, labelled so, and its
 * energy bound gets the difference from the damped (quasi-static) cycle. */
static int unseen_damping(const deap_material *mat, const deap_scene *s, const deap_sim_options *o,
                          const sim_plan *plan, const sim_stats *st, deap_sim_result *res,
                          deap_error *err) {
  const double Tn = res->natural_period_s;
  const double jumps = st->jump_conv_J[0] + st->jump_conv_J[1] + st->jump_conv_J[2];
  const int steps = s->actuation == DEAP_ACTUATION_ELECTRICAL && s->boundary != DEAP_BOUNDARY_PRESCRIBED;
  if (!(Tn > 0) || (res->quasi_static && !(jumps > 0)) || (!res->quasi_static && !steps))
    return DEAP_OK;
  const double w = 2 * M_PI / Tn;
  double n, tf;
  const double tan_d = deap__fidelity_unseen_loss(mat, w, &n, &tf);
  if (!(tan_d > 0)) return DEAP_OK;
  double store = deap_material_g_inf(mat), loss = 0;
  for (int k = 0; k < mat->n_prony; k++) {
    const double wt = w * mat->tau[k];
    store += mat->g[k] * wt * wt / (1 + wt * wt);
    loss += mat->g[k] * wt / (1 + wt * wt);
  }
  char wbuf[600], src[160];
  if (isnan(n))
    snprintf(src, sizeof src, "the material's loss_factor");
  else
    snprintf(src, sizeof src, "the fit's relaxation slope n = %.3g over %.3g-%.3g s "
             "(tan(n pi/2)); the material gives no loss_factor", n, tf, 5 * tf);
  if (res->quasi_static) {
    snprintf(wbuf, sizeof wbuf, "damping: the natural frequency %.4g Hz lies above what the "
             "relaxation fit resolves (fastest term %.3g s; its Prony terms give tan delta %.2g "
             "there): the inertia bound takes tan delta %.2g from %s", 1 / Tn, tf,
             store > 0 ? loss / store : 0, tan_d, src);
    add_warning(res, wbuf);
    return DEAP_OK;
  }
  /* dynamic: the same cycle quasi-static (the damped limit of the ringing) */
  deap_sim_options q = *o;
  q.trajectory = NULL;
  q.buffer = NULL;
  q.buffer_len = 0;
  q.dynamic_step_budget = 0;
  sim_plan qp = *plan;
  qp.inertia = 0;
  sim_model qm;
  deap__sim_model(mat, s, &qp, &qm);
  deap_sim_result *qr = deap_sim_result_alloc();
  sim_stats qst;
  if (!qr) return DEAP_FAIL(err, DEAP_ENOMEM, "out of memory");
  const int rc = deap__sim_run(&qm, mat, s, &q, 1, qr, &qst, NULL);
  const double diff = rc == DEAP_OK ? fabs(res->energy_converted_J - qr->energy_converted_J) : NAN;
  deap_sim_result_free(qr);
  if (isfinite(diff)) {
    add_item(res, "undamped-ringing", "dynamic-undamped", w * tf, 0, diff);
    res->error_bound_J += diff;
    res->work_error_bound_J += diff;
  }
  snprintf(wbuf, sizeof wbuf, "UNDAMPED dynamic answer: the film rings at %.4g Hz after the "
           "voltage steps, where the fit's Prony terms give tan delta %.2g (fastest term %.3g s); "
           "the film's high-frequency loss (tan delta %.2g from %s) is not in the dynamic model, "
           "so Cmin and the energy are a snapshot of the ringing (%.3g J from the damped, "
           "quasi-static cycle, added to the bound)",
           1 / Tn, store > 0 ? loss / store : 0, tf, tan_d, isnan(n) ? "the material's loss_factor"
           : "the fit's relaxation slope", diff);
  add_warning(res, wbuf);
  return DEAP_OK;
}

/* The checks of a completed cycle beyond finiteness: the ledger closes to its stated bound, and
 * the series loss stays inside the first-order model (sim.h: DEAP_SIM_LEDGER_TOL,
 * DEAP_SIM_SERIES_LOSS_MAX). */
static int ledger_checks(const deap_scene *s, const deap_sim_result *res, deap_error *err) {
  /* the ledger closes (work in = converted + actuation + dissipated + snap + elastic + kinetic)
   * to the stated bound or DEAP_SIM_LEDGER_TOL of its largest term: beyond it the numbers are
   * not those of the model (a frequency or phase far past what the steppers resolve) */
  const double terms[] = {res->work_in_J, res->energy_converted_J, res->actuation_energy_J,
                          res->dissipated_J, res->snap_loss_J, res->elastic_change_J,
                          res->kinetic_change_J};
  double big = 0;
  for (size_t i = 0; i < sizeof terms / sizeof terms[0]; i++) big = fmax(big, fabs(terms[i]));
  const double allowed = fmax(res->error_bound_J, DEAP_SIM_LEDGER_TOL * big);
  if (!(fabs(res->energy_balance_residual_J) <= allowed))
    return DEAP_FAIL(err, DEAP_ESOLVER,
                     "the energy ledger does not close: residual %.4g J against the stated "
                     "bound %.4g J (largest term %.4g J, energy converted %.4g J); the scene "
                     "(frequency %g Hz, phases of %.3g s and more, side %g m) is outside what "
                     "the simulation resolves",
                     res->energy_balance_residual_J, allowed, big, res->energy_converted_J,
                     s->frequency_Hz, fmin(fmin(s->phase_fraction[0], s->phase_fraction[1]),
                                           s->phase_fraction[2]) / s->frequency_Hz, s->side_m);
  /* the series loss I^2 Re is first order in Re C / (active phase): a small part of the
   * energy, or it is not this model's answer */
  if (s->series_resistance_ohm > 0 &&
      !(res->series_loss_J <= DEAP_SIM_SERIES_LOSS_MAX * fabs(res->energy_converted_J)))
    return deap__fail(err, DEAP_ESCENE, NULL, 0, 0, "series_resistance_ohm",
                      "series_resistance_ohm %g ohm: the first-order series loss I^2 Re is "
                      "%.4g J, more than %.0f %% of the %.4g J converted, where the model "
                      "(Re C = %.3g s small against the active phase, %.3g s) no longer holds",
                      s->series_resistance_ohm, res->series_loss_J,
                      100 * DEAP_SIM_SERIES_LOSS_MAX, res->energy_converted_J,
                      s->series_resistance_ohm * res->capacitance_max_F,
                      s->phase_fraction[1] / s->frequency_Hz);
  return DEAP_OK;
}

int deap_simulate(const deap_material *mat, const deap_scene *s, const deap_sim_options *opts,
                  deap_sim_result *res, deap_error *err) {
  return deap__simulate_plan(mat, s, opts, NULL, NULL, res, err);
}

int deap__simulate_plan(const deap_material *mat, const deap_scene *s, const deap_sim_options *opts,
                        const sim_plan *start, sim_plan *used, deap_sim_result *res,
                        deap_error *err) {
  deap__gsl_quiet();
  memset(res, 0, sizeof *res);
  res->first_limit = res->binding_limit = -1;
  const deap_sim_options o = opts ? *opts : deap_sim_default_options();
  if (!mat || !s) return DEAP_FAIL(err, DEAP_EINVAL, "no material or scene");
  int rc = deap_scene_validate(s, err);
  if (rc) return rc;
  if (!(o.rtol > 0) || !(o.atol > 0))
    return DEAP_FAIL(err, DEAP_EINVAL, "tolerances must be positive (rtol %g, atol %g)", o.rtol,
                     o.atol);
  if (!deap_integrator_get(o.integrator))
    return DEAP_FAIL(err, DEAP_EINVAL, "unknown integrator \"%s\" (explicit, implicit, rk8pd, "
                     "rkf45, msbdf, bsimp, rk4imp)", o.integrator);
  if (!(mat->C10 > 0) || !isfinite(mat->C20) || !isfinite(mat->C30))
    return DEAP_FAIL(err, DEAP_EINVAL,
                     "Yeoh constants C10 %g, C20 %g, C30 %g Pa: C10 must be > 0 (the small-strain "
                     "shear modulus is 2 C10) and all finite", mat->C10, mat->C20, mat->C30);
  if (mat->n_prony < 0 || mat->n_prony > DEAP_MAX_PRONY)
    return DEAP_FAIL(err, DEAP_EINVAL, "n_prony %d out of range", mat->n_prony);
  for (int k = 0; k < mat->n_prony; k++)
    if (!(mat->tau[k] > 0) || !(mat->g[k] >= 0))
      return DEAP_FAIL(err, DEAP_EINVAL, "Prony term %d: g %g, tau %g s invalid", k + 1,
                       mat->g[k], mat->tau[k]);
  if (!(deap_material_g_inf(mat) >= -1e-12))
    return DEAP_FAIL(err, DEAP_EINVAL, "sum of Prony g_k exceeds 1");

  sim_plan plan, up;
  if (start) plan = *start;
  else deap__fidelity_plan(mat, s, &o, &plan);
  const sim_plan plan0 = plan;
  deap_fidelity_item first[DEAP_MAX_FIDELITY_ITEMS];
  size_t n_first = 0;
  /* Trial runs go without the trajectory callback; the reported run calls it. Only the run that
   * undoes the inertia reduction on its own gets the dynamic step budget. */
  deap_sim_options quiet = o, run = o;
  quiet.trajectory = NULL;
  quiet.dynamic_step_budget = run.dynamic_step_budget = 0;
  sim_model m;
  sim_stats st;
  deap__sim_model(mat, s, &plan, &m);
  rc = deap__sim_run(&m, mat, s, &quiet, !plan.inertia, res, &st, err);
  int reran = 0;
  long refused = 0; /* steps of a dynamic undo stopped by its budget */
  if (rc == DEAP_OK) {
    const int n_up = deap__fidelity_bounds(mat, s, &o, &plan, &m, &st, res, &up);
    n_first = res->n_items;
    memcpy(first, res->items, n_first * sizeof first[0]);
    if (n_up > 0 && !o.full) {
      rc = undo_reductions(mat, s, &o, &plan, &up, &m, &st, res, &refused, err);
      reran = !refused; /* a budgeted or refused run went without the trajectory callback */
    }
  }
  if (rc == DEAP_OK && !reran && o.trajectory) {
    rc = deap__sim_run(&m, mat, s, &run, !plan.inertia, res, &st, err);
    if (rc == DEAP_OK) deap__fidelity_bounds(mat, s, &o, &plan, &m, &st, res, &up);
  }
  res->dynamic_steps_refused = refused;
  res->natural_period_s = natural_period(mat, s);
  if (rc == DEAP_OK) report_reductions(res, s, &o, &plan0, &plan, first, n_first);
  if (used) *used = plan;
  res->full = o.full != 0;
  res->quasi_static = !plan.inertia || deap_scene_moving_mass(s) <= 0;
  res->n_prony_kept = m.nk;
  res->leakage_time_s = leakage_time(s);
  res->energy_valid = 0;
  if (rc != DEAP_OK) return rc;
  res->energy_valid = res->completed && res->first_limit < 0;

  numerical_item(mat, s, &m, &o, &quiet, res);
  rc = unseen_damping(mat, s, &o, &plan, &st, res, err);
  if (rc) return rc;

  if (!(res->pull_in_stretch > 0) && s->boundary != DEAP_BOUNDARY_PRESCRIBED) {
    char w[200];
    const int frame_end = s->boundary == DEAP_BOUNDARY_FRAME &&
                          res->pull_in_search_max_stretch < 20 * s->prestretch;
    snprintf(w, sizeof w, "no pull-in on the equilibrium curve up to stretch %.4g (%s)",
             res->pull_in_search_max_stretch,
             frame_end ? "lp / sqrt(area_ratio), where the electrode reaches the window's edge"
                       : "20 lp, the end of the search");
    add_warning(res, w);
  }
  film_compression_warning(mat, &m, &st, res);
  deap__sim_long_term(mat, s, res);
  if (res->long_term_limit >= 0) {
    char w[240];
    snprintf(w, sizeof w, "holding %.4g V creeps to %s in the long term (g_inf law: %s), on the "
             "time scale of the slowest relaxation, %.3g s", res->long_term_voltage_V,
             deap_limit_name(res->long_term_limit),
             isfinite(res->long_term_stretch) ? "equilibrium stretch beyond the limit"
                                              : "no equilibrium, the film creeps through pull-in",
             res->long_term_time_s);
    add_warning(res, w);
  }
  if (s->series_resistance_ohm > 0 &&
      s->series_resistance_ohm * res->capacitance_max_F > 0.01 * s->phase_fraction[1] / s->frequency_Hz)
    add_warning(res, "series resistance time Re C is not small against the active phase: the "
                     "first-order loss I^2 Re is approximate");
  /* A completed cycle must have a finite ledger: overflow (absurd geometry or frequency) is an
   * error, not a table of inf and nan. */
  if (res->completed) {
    const double ledger[] = {res->stretch_max, res->stretch_min, res->capacitance_max_F,
                             res->capacitance_min_F, res->charge_moved_C, res->energy_converted_J,
                             res->losses_J, res->energy_harvested_J, res->power_W, res->work_in_J,
                             res->dissipated_J};
    for (size_t i = 0; i < sizeof ledger / sizeof ledger[0]; i++)
      if (!isfinite(ledger[i]))
        return DEAP_FAIL(err, DEAP_ESOLVER,
                         "the cycle's energy ledger is not finite (overflow): check the scene's "
                         "geometry, voltage and frequency for physically plausible values");
    return ledger_checks(s, res, err);
  }
  return DEAP_OK;
}
