/* The generator cycle of an equibiaxial membrane (model.md section 3), quasi-static (equilibrium
 * root finding, GSL roots) or dynamic (equation of motion, GSL odeiv2), with the QLV internal
 * variables h_k carried through every phase in their differential form
 *   dh_k/dt = -h_k / tau_k + g_k dD/dt,   P = (s_el D + P_off + sum_k h_k) / s(l)
 * (s_el = g_inf and P_off = 0 for the full model; folded frozen terms add to both), where the
 * driver D is the material's formulation (src/qlv.c): D = Pe, s = 1 for nominal-stress QLV,
 * D = l Pe (the Cauchy stress), s = l for the FE-consistent variant. The active film is a slack
 * film (the material's slack model, as in deap_qlv_stress): it carries no compression; with the
 * "film" model its internal variables then follow the driver at which its stress is zero
 * (src/sim_qs.c, src/sim_ode.c) until the grip takes it up again. The frame's annulus integrates
 * the material's formulation too but keeps its compression (no tension-field model: reported as
 * loss of tension, with where and how much).
 *
 * Notes on the paper (Jean-Mistral et al., section 3.1):
 *  - eq. 9 prints the elastic term as -6 x20 x30 (l^2 - l^-4)[...]; the derivative of the Yeoh
 *    energy gives -2 x20 x30 (l - l^-5) W'(I1), which is what deap_yeoh_stress(EQUIBIAXIAL)
 *    returns; the consistent form is used here. Its weight term (x30/(x10 l^2)) m g is replaced by
 *    the weight m g of a hanging mass acting on the moving edge (dead-load boundary only).
 *  - eq. 2, 1/2 (Cmax Vmin^2 - Cmin Vmax^2), is negative for a constant-charge cycle: a typo.
 *    Sign convention here: energy delivered to the electrical side is positive, computed for every
 *    cycle type as the conversion integral -int 1/2 V^2 dC over the harvesting phase, which gives
 *    1/2 (Cmax - Cmin) V^2 at constant voltage and 1/2 Q^2 (1/Cmin - 1/Cmax) at constant charge.
 *
 * Edge-force convention (per edge of the active square, N): elastic F_el = L0 H0 P(l),
 * electrostatic F_es = e0 er V^2 l^3 L0 / H0, motion m L0 l'' = F_ext + F_frame - F_el + F_es.
 * Energy rates are 2 L0 F v (two in-plane directions), kinetic energy m L0^2 v^2.
 *
 * The cycle (paper figure 3), phases with smooth quintic ramps s(u) = u^3 (10 - 15 u + 6 u^2),
 * so the load's acceleration is continuous and the dynamic cycle tends to the quasi-static one:
 *  0 stretch: position lp -> lmax, voltage off (electrical actuation: force held, the actuation
 *    voltage ramps 0 -> Vact and the film expands to its equilibrium lmax);
 *  1 active: primed at lmax (constant voltage: source at Vh; constant charge: Q = C(lmax) Vh then
 *    isolated); prescribed boundary: position lmax -> lp; otherwise the edge force ramps from the
 *    balance at lmax to the force that held the relaxed film at lp and the film contracts to its
 *    equilibrium under voltage. Priming and charge recovery are ideal (lossless) events;
 *  2 return: charge recovered, voltage off, position back to lp (electrical actuation: force held,
 *    the film relaxes).
 *
 * Files: this one builds the model and runs the cycle (phase events, ledger, limits summary);
 * src/sim_qs.c is the quasi-static stepper, src/sim_ode.c the ODE driver, src/sim_limits.c the
 * pull-in and the margins along the trajectory. */
#include "deapfit/sim.h"
#include "internal.h"
#include "sim_internal.h"

#include <gsl/gsl_roots.h>
#include <math.h>
#include <string.h>

#ifndef M_PI
#define M_PI 3.14159265358979323846
#endif

/* ---------- model building ---------- */

void deap__sim_model(const deap_material *mat, const deap_scene *s, const sim_plan *plan,
                     sim_model *m) {
  memset(m, 0, sizeof *m);
  m->L0 = s->side_m;
  m->H0 = s->thickness_m;
  m->V0 = m->L0 * m->L0 * m->H0;
  m->eps = DEAP_EPSILON0 * s->permittivity;
  m->mass = deap_scene_moving_mass(s);
  m->M = m->mass * m->L0;
  m->lp = s->prestretch;
  m->lmax = deap_scene_lmax(s);
  m->C[0] = mat->C10;
  m->C[1] = mat->C20;
  m->C[2] = mat->C30;
  m->s_el = deap_material_g_inf(mat);
  m->P_off = 0;
  m->form = mat->formulation;
  m->slack = mat->slack;
  const double pe_lp = deap__sim_drv(m, m->lp, NULL);
  for (int k = 0; k < mat->n_prony; k++) {
    const int act = plan ? plan->prony_action[k] : PRONY_KEEP;
    if (act == PRONY_KEEP) {
      m->g[m->nk] = mat->g[k];
      m->tau[m->nk] = mat->tau[k];
      m->nk++;
    } else if (act == PRONY_FROZEN) {
      /* Frozen over the simulated time from the relaxed state at lp: h_k = g_k (D - D(lp)). */
      m->s_el += mat->g[k];
      m->P_off -= mat->g[k] * pe_lp;
    } /* relaxed: h_k = 0, the term carries no stress */
  }
  m->frame = s->boundary == DEAP_BOUNDARY_FRAME;
  m->r = s->area_ratio;
  m->frame_elements = s->frame_elements;
  m->cycle = s->cycle;
  m->actuation = s->actuation;
  m->boundary = s->boundary;
  m->Vh = s->voltage_V;
  m->Vact = s->actuation_voltage_V;
  const int leak = plan ? plan->leakage : 1;
  m->Rp = leak ? s->film_resistance_ohm : INFINITY;
  m->rho_e = leak ? s->resistivity_ohm_m : INFINITY;
  m->Re = s->series_resistance_ohm;
  const int grav = plan ? plan->gravity : 1;
  m->F_grav = grav ? m->mass * s->gravity_m_per_s2 : 0;
  const double T = 1.0 / s->frequency_Hz;
  for (int i = 0; i < 3; i++) m->T[i] = s->phase_fraction[i] * T;
  m->sine = s->waveform == DEAP_WAVEFORM_SINE && s->boundary == DEAP_BOUNDARY_PRESCRIBED;
}

double deap__sim_stiffness_instant(const deap_material *mat, const deap_scene *s, double l) {
  const double C[3] = {mat->C10, mat->C20, mat->C30};
  double dpe;
  deap_yeoh_stress(DEAP_MODE_EQUIBIAXIAL, C, l, NULL, &dpe);
  return s->side_m * s->thickness_m * dpe;
}

/* ---------- the evaluation of forces and rates at one instant ---------- */

static void source_voltage(const phase *ph, double t, double *V, double *dV) {
  const double u = ph->T > 0 ? (t - ph->t0) / ph->T : 1;
  *V = ph->V0 + (ph->V1 - ph->V0) * deap__smooth(u);
  *dV = ph->T > 0 ? (ph->V1 - ph->V0) * deap__dsmooth(u) / ph->T : 0;
}

void deap__sim_position(const sim_model *m, const phase *ph, double t, double *l, double *v,
                        double *a) {
  double lv, vv, av;
  if (m->sine) {
    /* l = lp + (lmax - lp) (1 - cos w t) / 2 over the cycle, whatever the phase */
    const double T = m->T[0] + m->T[1] + m->T[2], w = 2 * M_PI / T, A = 0.5 * (m->lmax - m->lp);
    lv = m->lp + A * (1 - cos(w * t));
    vv = A * w * sin(w * t);
    av = A * w * w * cos(w * t);
  } else {
    const double u = ph->T > 0 ? (t - ph->t0) / ph->T : 1;
    const double d = ph->l1 - ph->l0;
    lv = ph->l0 + d * deap__smooth(u);
    vv = ph->T > 0 ? d * deap__dsmooth(u) / ph->T : 0;
    av = ph->T > 0 ? d * deap__d2smooth(u) / (ph->T * ph->T) : 0;
  }
  *l = lv;
  if (v) *v = vv;
  if (a) *a = av;
}

void deap__sim_evaluate(const run_ctx *c, double t, const double *y, inst *x) {
  const sim_model *m = c->m;
  const phase *ph = c->ph;
  const double u = ph->T > 0 ? (t - ph->t0) / ph->T : 1;
  if (ph->mech == MECH_POSITION) {
    deap__sim_position(m, ph, t, &x->l, &x->v, &x->a);
  } else {
    x->l = y[Y_L];
    x->v = y[Y_V];
  }
  const double *h = y + Y_H;
  x->pe = deap__sim_drv(m, x->l, &x->dpe);
  x->P = deap__sim_film_stress(m, x->l, x->pe, h, ph->mech == MECH_POSITION, &x->P_taut);
  x->Fel = m->L0 * m->H0 * x->P;
  x->Pp = x->Ffr = x->E_frame = x->W_frame = 0;
  if (c->ann) {
    deap__annulus_out o;
    deap__annulus_get(c->ann, &o);
    x->Pp = o.min_passive_stress_Pa;
    x->Pp_R = o.min_passive_radius_m;
    x->Pp_dir = o.min_passive_dir;
    x->E_frame = o.passive_elastic_J;
    x->W_frame = o.passive_branch_work_J;
    x->Ffr = m->L0 * m->H0 * o.traction_Pa;
    if (c->frame_live) {
      /* dynamic: the massless annulus in balance at this trial stretch, its internal variables
       * advanced from the state committed at frame_t (Pe linear in time since then) */
      double T;
      x->Ffr = deap__annulus_pull(c->ann, fmax(t - c->frame_t, 0), 1, x->l, m->lp, &T, NULL, NULL)
                   ? NAN : m->L0 * m->H0 * T;
    }
  }
  x->Cf = deap__sim_cap(m, x->l);
  double dV = 0;
  if (ph->elec == ELEC_VOLTAGE) {
    source_voltage(ph, t, &x->V, &dV);
    x->q = x->Cf * x->V;
  } else if (ph->elec == ELEC_CHARGE) {
    x->q = y[c->iq];
    x->V = x->q / x->Cf;
  } else {
    x->V = x->q = 0;
  }
  x->Fes = deap__sim_fes(m, x->l, x->V);
  if (ph->mech == MECH_POSITION) {
    x->Fext = m->M * x->a - x->Ffr + x->Fel - x->Fes;
    x->Fag = x->Fext - m->F_grav;
  } else {
    x->Fag = ph->F0 + (ph->F1 - ph->F0) * deap__smooth(u);
    x->Fext = x->Fag + m->F_grav;
    x->a = m->M > 0 ? (x->Fext + x->Ffr - x->Fel + x->Fes) / m->M : 0;
  }
  const double rp = deap__sim_film_rp(m, x->l);
  x->I = 0;
  if (ph->elec == ELEC_VOLTAGE) {
    const double dC = 4 * x->Cf / x->l * x->v;
    x->I = x->V * dC + x->Cf * dV + (isfinite(rp) ? x->V / rp : 0);
  }
}

deap_sim_options deap_sim_default_options(void) {
  return (deap_sim_options){.full = 0,
                            .dynamics = DEAP_DYNAMICS_AUTO,
                            .integrator = "explicit",
                            .rtol = 1e-8,
                            .atol = 1e-10,
                            .qs_steps = 64,
                            .cycles = 1,
                            .fidelity_tol = 1e-3,
                            .dynamic_step_budget = 20000,
                            .max_steps = 0,
                            .samples_per_phase = 100,
                            .trajectory = NULL,
                            .user_data = NULL,
                            .buffer = NULL,
                            .buffer_len = 0};
}


/* ---------- one run ---------- */

static void build_phases(const sim_model *m, phase ph[3]) {
  const int elec_on = m->cycle == DEAP_CYCLE_CONSTANT_CHARGE ? ELEC_CHARGE : ELEC_VOLTAGE;
  double t0 = 0;
  for (int i = 0; i < 3; i++) {
    ph[i] = (phase){.role = i, .T = m->T[i], .t0 = t0};
    t0 += m->T[i];
  }
  if (m->actuation == DEAP_ACTUATION_MECHANICAL) {
    ph[0].mech = MECH_POSITION;
    ph[0].l0 = m->lp;
    ph[0].l1 = m->lmax;
    ph[0].elec = ELEC_OFF;
    ph[1].mech = m->boundary == DEAP_BOUNDARY_PRESCRIBED ? MECH_POSITION : MECH_FORCE;
    ph[1].l0 = m->lmax;
    ph[1].l1 = m->lp;
    ph[1].elec = elec_on;
    ph[1].V0 = ph[1].V1 = m->Vh;
    ph[2].mech = MECH_POSITION;
    ph[2].l1 = m->lp;
    ph[2].elec = ELEC_OFF;
  } else {
    ph[0].mech = MECH_FORCE;
    ph[0].elec = ELEC_VOLTAGE;
    ph[0].V0 = 0;
    ph[0].V1 = m->Vact;
    ph[1].mech = MECH_FORCE;
    ph[1].elec = elec_on;
    ph[1].V0 = ph[1].V1 = m->Vh;
    ph[2].mech = MECH_FORCE;
    ph[2].elec = ELEC_OFF;
  }
}

/* Reset what a run fills. */
static void run_reset(deap_sim_result *res, sim_stats *st) {
  memset(st, 0, sizeof *st);
  res->completed = 0;
  res->stretch_max = -INFINITY;
  res->stretch_min = INFINITY;
  res->voltage_max_V = 0;
  for (int i = 0; i < DEAP_N_LIMITS; i++) res->margin[i] = res->limit_time_s[i] = NAN;
  res->pull_in_margin_kind = 0;
  res->steps = res->rhs_evals = 0;
  res->n_samples = 0;
}

/* The force that held the relaxed film at lp (weight excluded). */
static double hold_force(run_ctx *c, const double *y) {
  const sim_model *m = c->m;
  inst x0;
  const phase hold = {.mech = MECH_FORCE, .elec = ELEC_OFF, .T = 1};
  const phase *saved = c->ph;
  c->ph = &hold;
  deap__sim_evaluate(c, 0, y, &x0);
  c->ph = saved;
  return x0.Fel - x0.Ffr - (m->actuation == DEAP_ACTUATION_ELECTRICAL ? m->F_grav : 0);
}

/* Events at the start of phase p: position control stops the edge (the load absorbs its kinetic
 * energy), the charge is primed or recovered, force ramps start in balance, and the active phase
 * records Cmax. */
static void phase_start(sim_run *r, int p, double F_hold) {
  const sim_model *m = r->m;
  phase *P = &r->ph[p];
  run_ctx *c = &r->c;
  double *y = r->y;
  c->ph = P;
  if (P->mech == MECH_POSITION && !m->sine) { /* a sine moves on through the phase change */
    if (p == 2 || (p == 1 && m->actuation == DEAP_ACTUATION_MECHANICAL)) P->l0 = y[Y_L];
    y[c->iw + LEDGER_WORK_IN] -= m->mass * m->L0 * m->L0 * y[Y_V] * y[Y_V];
    y[Y_V] = 0;
  }
  if (P->elec == ELEC_CHARGE) y[c->iq] = deap__sim_cap(m, y[Y_L]) * m->Vh;
  else y[c->iq] = 0;
  if (P->mech == MECH_FORCE) {
    if (m->actuation == DEAP_ACTUATION_ELECTRICAL) {
      P->F0 = P->F1 = F_hold;
    } else {
      /* Start in balance at the current stretch with the voltage on. */
      inst xs;
      P->F0 = 0;
      P->F1 = 0;
      deap__sim_evaluate(c, P->t0, y, &xs);
      P->F0 = xs.Fel - xs.Ffr - xs.Fes - m->F_grav;
      P->F1 = F_hold;
    }
  }
  if (p == 1) {
    inst xs;
    deap__sim_evaluate(c, P->t0, y, &xs);
    if (r->last) {
      r->res->capacitance_max_F = xs.Cf;
      r->res->capacitance_plateau_start_F = xs.Cf;
      r->res->energy_step_J = 0;
      r->res->charge_moved_C = xs.q;
    }
  }
}

/* After the active phase of the reported cycle: Cmin and the charge moved. */
static void active_end(sim_run *r) {
  const phase *P = &r->ph[1];
  deap_sim_result *res = r->res;
  inst xe;
  deap__sim_evaluate(&r->c, P->t0 + P->T, r->y, &xe);
  res->capacitance_min_F = xe.Cf;
  res->charge_moved_C = r->m->cycle == DEAP_CYCLE_CONSTANT_CHARGE ? res->charge_moved_C
                                                                 : res->charge_moved_C - xe.q;
}

/* The cycle ledger of the reported cycle from the final state. */
static void fill_ledger(const run_ctx *c, const deap_scene *s, const double *y, double E_el0,
                        double KE0, deap_sim_result *res) {
  const sim_model *m = c->m;
  const double *w = y + c->iw;
  res->work_in_J = w[LEDGER_WORK_IN];
  res->energy_converted_J = w[LEDGER_CONVERTED];
  res->actuation_energy_J = w[LEDGER_ACTUATION];
  res->actuation_J = -res->actuation_energy_J;
  res->dissipated_J = w[LEDGER_DISSIPATED];
  res->snap_loss_J = w[LEDGER_SNAP];
  res->leakage_loss_J = w[LEDGER_LEAKAGE];
  res->series_loss_J = w[LEDGER_SERIES];
  res->losses_J = res->leakage_loss_J + res->series_loss_J;
  res->energy_net_J = res->energy_converted_J - res->actuation_J - res->losses_J;
  res->energy_harvested_J = res->energy_net_J;
  res->elastic_change_J = deap__sim_elastic_energy(c, y[Y_L]) - E_el0;
  res->kinetic_change_J = m->mass * m->L0 * m->L0 * y[Y_V] * y[Y_V] - KE0;
  res->energy_balance_residual_J =
      res->work_in_J - (res->energy_converted_J + res->actuation_energy_J + res->dissipated_J +
                        res->snap_loss_J + res->elastic_change_J + res->kinetic_change_J);
  /* The paper's convention (its eq. 2 read at the harvesting voltage): the active phase taken to
   * end at C(lp) whatever the equilibrium under voltage. */
  const double C_lp = deap__sim_cap(m, m->lp), Cmax = res->capacitance_max_F;
  if (m->cycle == DEAP_CYCLE_CONSTANT_CHARGE) {
    const double Q = Cmax * m->Vh;
    res->energy_paper_convention_J = 0.5 * Q * Q * (1 / C_lp - 1 / Cmax);
  } else {
    res->energy_paper_convention_J = 0.5 * (Cmax - C_lp) * m->Vh * m->Vh;
  }
  res->period_s = m->T[0] + m->T[1] + m->T[2];
  res->mass_for_density_kg = deap_scene_film_mass(s);
  res->energy_density_J_per_kg = res->energy_harvested_J / res->mass_for_density_kg;
  res->power_W = res->energy_harvested_J / res->period_s;
}

/* The first limit crossed and the binding (smallest-margin) limit. */
static void find_limits(deap_sim_result *res) {
  res->first_limit = -1;
  res->binding_limit = -1;
  double tmin = INFINITY, mmin = INFINITY;
  for (int i = 0; i < DEAP_N_LIMITS; i++) {
    if (!isnan(res->limit_time_s[i]) && res->limit_time_s[i] < tmin) {
      tmin = res->limit_time_s[i];
      res->first_limit = i;
    }
    if (!isnan(res->margin[i]) && res->margin[i] < mmin) {
      mmin = res->margin[i];
      res->binding_limit = i;
    }
  }
}

/* The cycles from the relaxed state; the last is recorded. */
static int run_cycles(sim_run *r, int quasi_static, double F_hold, double *E_el0, double *KE0,
                      deap_error *err) {
  const sim_model *m = r->m;
  double *y = r->y;
  const int cycles = r->o->cycles > 0 ? r->o->cycles : 1;
  int rc = DEAP_OK;
  for (int cyc = 0; cyc < cycles && rc == DEAP_OK; cyc++) {
    r->last = cyc == cycles - 1;
    r->tr.record = r->last;
    if (r->last) {
      for (int w = 0; w < LEDGER_N; w++) y[r->c.iw + w] = 0;
      *E_el0 = deap__sim_elastic_energy(&r->c, y[Y_L]);
      *KE0 = m->mass * m->L0 * m->L0 * y[Y_V] * y[Y_V];
      r->tr.have_prev = 0;
    }
    for (int p = 0; p < 3 && rc == DEAP_OK; p++) {
      phase_start(r, p, F_hold);
      rc = quasi_static ? deap__sim_qs_phase(r, p, err) : deap__sim_ode_phase(r, p, err);
      if (rc) break;
      if (p == 1 && r->last) active_end(r);
    }
  }
  return rc;
}

void deap__sim_state_free(sim_state *s) {
  if (!s) return;
  deap__annulus_free(s->frame);
  s->frame = NULL;
}

int deap__sim_run(const sim_model *m_in, const deap_material *mat, const deap_scene *s,
                  const deap_sim_options *o, int quasi_static, deap_sim_result *res,
                  sim_stats *st, deap_error *err) {
  return deap__sim_run_state(m_in, mat, s, o, quasi_static, NULL, NULL, res, st, err);
}

/* The end state of a run into *end (the frame cloned, or assigned into end's own clone). */
static int save_state(const sim_run *r, sim_state *end, deap_error *err) {
  memcpy(end->y, r->y, sizeof end->y);
  end->film_slack = r->c.film_slack;
  end->film_drv = r->c.film_drv;
  if (!r->c.ann) return DEAP_OK;
  if (end->frame) {
    deap__annulus_assign(end->frame, r->c.ann);
    return DEAP_OK;
  }
  return deap__annulus_clone(r->c.ann, &end->frame, err);
}

int deap__sim_run_state(const sim_model *m_in, const deap_material *mat, const deap_scene *s,
                        const deap_sim_options *o, int quasi_static, const sim_state *start,
                        sim_state *end, deap_sim_result *res, sim_stats *st, deap_error *err) {
  if (m_in->M <= 0) quasi_static = 1;
  sim_model mm = *m_in;
  if (quasi_static) mm.M = mm.mass = 0; /* no inertia, no kinetic energy (the weight stays) */
  const sim_model *m = &mm;
  run_reset(res, st);

  sim_run r = {.m = m, .o = o, .res = res, .st = st};
  build_phases(m, r.ph);
  r.c = (run_ctx){.m = m, .ph = &r.ph[0], .rhs = 0};
  r.c.nstate = Y_H + m->nk;
  r.c.iq = r.c.nstate++;
  r.c.iw = r.c.nstate;
  r.c.nstate += LEDGER_N;
  r.y[Y_L] = m->lp;
  int rc = deap__sim_frame_open(m, !quasi_static, &r.c.ann, err);
  if (rc == DEAP_OK && r.c.ann) rc = deap__annulus_clone(r.c.ann, &r.frame0, err);
  if (rc) {
    deap__annulus_free(r.c.ann);
    return rc;
  }
  r.c.frame_live = !quasi_static;

  /* Pull-in of this scene (the margin uses it in force-controlled phases). */
  double pl, pv, F1pull;
  sim_model pm;
  deap__sim_pull_model(mat, s, 0, &pm, &F1pull);
  deap__sim_pull_in_model(&pm, F1pull, &pl, &pv);
  res->pull_in_stretch = pl;
  res->pull_in_voltage_V = pv;
  res->pull_in_search_max_stretch = deap__sim_search_max(&pm);
  r.tr = (tracker){.s = s, .m = m, .pull_V = pv,
                   .pull_applies = m->boundary != DEAP_BOUNDARY_PRESCRIBED, .res = res, .st = st,
                   .o = o, .pe_lp = deap__sim_drv(m, m->lp, NULL)};
  const double F_hold = hold_force(&r.c, r.y); /* of the relaxed film, whatever the start */
  if (start) {
    /* the internal variables and stretch at the start; charge and ledger start at zero */
    for (int i = 0; i < Y_H + m->nk; i++) r.y[i] = start->y[i];
    r.c.film_slack = start->film_slack;
    r.c.film_drv = start->film_drv;
    if (r.c.ann && start->frame) {
      deap__annulus_assign(r.c.ann, start->frame);
      deap__annulus_assign(r.frame0, start->frame);
    }
  }

  r.id = deap_integrator_get(o->integrator);
  if (!r.id) {
    deap__annulus_free(r.c.ann);
    deap__annulus_free(r.frame0);
    return DEAP_FAIL(err, DEAP_EINVAL, "unknown integrator \"%s\"", o->integrator);
  }
  res->integrator = quasi_static ? "none" : r.id->name;
  r.nw = gsl_root_fdfsolver_alloc(gsl_root_fdfsolver_newton);
  r.br = gsl_root_fsolver_alloc(gsl_root_fsolver_brent);
  if (!r.nw || !r.br) {
    deap__annulus_free(r.c.ann);
    deap__annulus_free(r.frame0);
    gsl_root_fdfsolver_free(r.nw);
    gsl_root_fsolver_free(r.br);
    return DEAP_FAIL(err, DEAP_ENOMEM, "out of memory");
  }
  r.nqs = o->qs_steps > 1 ? o->qs_steps : 2;
  r.nsm = o->samples_per_phase > 1 ? o->samples_per_phase : 2;
  double E_el0 = 0, KE0 = 0;
  rc = run_cycles(&r, quasi_static, F_hold, &E_el0, &KE0, err);
  res->rhs_evals = r.c.rhs + r.evals;
  res->n_samples = r.tr.n_buf;
  gsl_root_fdfsolver_free(r.nw);
  gsl_root_fsolver_free(r.br);
  if (rc == DEAP_ESTOPPED) {
    deap__annulus_free(r.c.ann);
    deap__annulus_free(r.frame0);
    return DEAP_FAIL(err, DEAP_ESTOPPED, "stopped by the trajectory callback");
  }
  fill_ledger(&r.c, s, r.y, E_el0, KE0, res);
  if (end && rc == DEAP_OK) {
    const int sc = save_state(&r, end, err);
    if (sc) rc = sc;
  }
  deap__annulus_free(r.c.ann);
  deap__annulus_free(r.frame0);
  st->time_on = m->T[1] + (m->actuation == DEAP_ACTUATION_ELECTRICAL ? m->T[0] : 0);
  res->completed = rc == DEAP_OK;
  find_limits(res);
  return rc;
}
