/* Failure limits of the generator cycle (model.md section 3): the pull-in of the scene's
 * equilibrium curve and the margins, extremes and bound statistics recorded along the
 * trajectory. */
#include "deapfit/sim.h"
#include "internal.h"
#include "sim_internal.h"

#include <gsl/gsl_errno.h>
#include <gsl/gsl_roots.h>
#include <math.h>

const char *deap_limit_name(int limit) {
  static const char *const names[DEAP_N_LIMITS] = {"rupture", "breakdown", "pull-in",
                                                   "loss-of-tension"};
  return limit >= 0 && limit < DEAP_N_LIMITS ? names[limit] : "none";
}
/* ---------- pull-in ---------- */

typedef struct pull_ctx {
  const sim_model *m;
  double F1; /* agent force at the end of the active phase (weight excluded) */
  const deap__annulus *ann; /* the frame (its elastic branch gives the pull), or NULL */
} pull_ctx;

/* G(l) = F_el - F_frame - F_ext with the static (folded) elastic law; V^2 = G H0 / (eps L0 l^3). */
static double pull_G(const pull_ctx *p, double l, double *dG) {
  const sim_model *m = p->m;
  double dD;
  const double D = deap__sim_drv(m, l, &dD);
  const double P = deap__qlv_nominal(m->form, l, m->s_el * D + m->P_off);
  double G = m->L0 * m->H0 * P - p->F1 - m->F_grav;
  /* dP/dl: s_el D' (nominal), (s_el D' - P) / l (Cauchy: P = (s_el D + P_off) / l) */
  double d = m->form == DEAP_FORM_QLV_CAUCHY ? m->L0 * m->H0 * (m->s_el * dD - P) / l
                                              : m->L0 * m->H0 * m->s_el * dD;
  if (p->ann) {
    double T = NAN, dT = NAN;
    if (deap__annulus_pull(p->ann, 0, 0, l, m->lp, &T, &dT, NULL)) T = dT = NAN;
    G -= m->L0 * m->H0 * T;
    d -= m->L0 * m->H0 * dT;
  }
  if (dG) *dG = d;
  return G;
}

static double pull_N(double l, void *params) {
  double dG;
  const double G = pull_G(params, l, &dG);
  return dG * l - 3 * G;
}

void deap__sim_pull_model(const deap_material *mat, const deap_scene *s, int long_term,
                          sim_model *m, double *F1) {
  sim_plan plan = {.inertia = 0, .leakage = 0, .gravity = 1};
  const double Ta = s->phase_fraction[1] / s->frequency_Hz;
  for (int k = 0; k < mat->n_prony; k++)
    plan.prony_action[k] = mat->tau[k] >= Ta && !long_term ? PRONY_FROZEN : PRONY_RELAXED;
  deap__sim_model(mat, s, &plan, m);
  /* The force that held the relaxed film at lp (long-term law g_inf Pe). */
  const double rel = deap_material_g_inf(mat) * deap__sim_pe(m, m->lp, NULL);
  *F1 = s->boundary == DEAP_BOUNDARY_FRAME ? 0.0 : m->L0 * m->H0 * rel;
}

/* The electrode cannot pass the window's edge: r(A) < r(B) = lp B, l < lp / sqrt(r). */
double deap__sim_search_max(const sim_model *m) {
  double hi = 20 * m->lp;
  if (m->frame) hi = fmin(hi, m->lp / sqrt(m->r) * (1 - 1e-9));
  return hi;
}

static int pull_in_search(const pull_ctx *pc, double *stretch, double *voltage);

int deap__sim_pull_in_model(const sim_model *m, double F1, double *stretch, double *voltage) {
  pull_ctx p = {.m = m, .F1 = F1};
  *stretch = *voltage = NAN;
  deap__annulus *ann = NULL;
  if (deap__sim_frame_open(m, 0, &ann, NULL)) return DEAP_ENOMEM;
  p.ann = ann;
  const int rc = pull_in_search(&p, stretch, voltage);
  deap__annulus_free(ann);
  return rc;
}

/* The first maximum of V(l) on the equilibrium curve from lp. */
static int pull_in_search(const pull_ctx *pc, double *stretch, double *voltage) {
  pull_ctx p = *pc;
  const sim_model *m = p.m;
  double lo = m->lp * (1 + 1e-9);
  const double hi = deap__sim_search_max(m);
  const int n = 120; /* geometric steps of 2.5 %: brackets the first maximum of V(l) */
  double a = lo, Na = pull_N(a, &p);
  for (int i = 1; i <= n; i++) {
    const double b = lo * pow(hi / lo, (double)i / n);
    const double Nb = pull_N(b, &p);
    if (Na > 0 && Nb <= 0) {
      gsl_function F = {.function = pull_N, .params = &p};
      gsl_root_fsolver *s = gsl_root_fsolver_alloc(gsl_root_fsolver_brent);
      if (!s) return DEAP_ENOMEM;
      gsl_root_fsolver_set(s, &F, a, b);
      double root = 0.5 * (a + b);
      for (int it = 0; it < 200; it++) {
        if (gsl_root_fsolver_iterate(s)) break;
        root = gsl_root_fsolver_root(s);
        const double x0 = gsl_root_fsolver_x_lower(s), x1 = gsl_root_fsolver_x_upper(s);
        if (gsl_root_test_interval(x0, x1, 0, 1e-15) == GSL_SUCCESS) break;
      }
      gsl_root_fsolver_free(s);
      const double G = pull_G(&p, root, NULL);
      *stretch = root;
      *voltage = G > 0 ? sqrt(G * m->H0 / (m->eps * m->L0 * root * root * root)) : NAN;
      return DEAP_OK;
    }
    a = b;
    Na = Nb;
  }
  return DEAP_OK;
}

int deap_pull_in(const deap_material *mat, const deap_scene *s, double *stretch, double *voltage,
                 deap_error *err) {
  deap__gsl_quiet();
  const int rc = deap_scene_validate(s, err);
  if (rc) return rc;
  sim_model m;
  double F1;
  deap__sim_pull_model(mat, s, 0, &m, &F1);
  return deap__sim_pull_in_model(&m, F1, stretch, voltage);
}

/* ---------- the long term under a held voltage ---------- */

typedef struct held_ctx {
  pull_ctx p;
  double V2; /* held voltage squared */
} held_ctx;

/* G(l) - F_es(l, V): zero at an equilibrium under the held voltage, rising through it on the
 * stable branch. */
static double held_f(double l, void *params) {
  const held_ctx *h = params;
  const sim_model *m = h->p.m;
  return pull_G(&h->p, l, NULL) - m->eps * h->V2 * l * l * l * m->L0 / m->H0;
}

/* The first equilibrium above lp under voltage V, NAN if none up to the search range. */
static double held_equilibrium(const sim_model *m, const deap__annulus *ann, double F1, double V) {
  held_ctx h = {.p = {.m = m, .F1 = F1, .ann = ann}, .V2 = V * V};
  const double lo = m->lp * (1 + 1e-9), hi = deap__sim_search_max(m);
  const int n = 240;
  double a = lo, fa = held_f(a, &h);
  for (int i = 1; i <= n; i++) {
    const double b = lo * pow(hi / lo, (double)i / n);
    const double fb = held_f(b, &h);
    if (fa <= 0 && fb > 0) {
      double x0 = a, x1 = b;
      for (int it = 0; it < 200 && x1 - x0 > 1e-14 * x1; it++) { /* bisection: f continuous */
        const double c = 0.5 * (x0 + x1);
        if (held_f(c, &h) > 0) x1 = c;
        else x0 = c;
      }
      return 0.5 * (x0 + x1);
    }
    a = b;
    fa = fb;
  }
  return NAN;
}

void deap__sim_long_term(const deap_material *mat, const deap_scene *s, deap_sim_result *res) {
  res->long_term_voltage_V = res->long_term_stretch = NAN;
  res->long_term_time_s = NAN;
  for (int i = 0; i < DEAP_N_LIMITS; i++) res->long_term_margin[i] = NAN;
  res->long_term_limit = -1;
  /* voltages held under a load that does not hold the stretch */
  double V = 0;
  if (s->actuation == DEAP_ACTUATION_ELECTRICAL) V = s->actuation_voltage_V;
  if (s->boundary != DEAP_BOUNDARY_PRESCRIBED && s->cycle == DEAP_CYCLE_CONSTANT_VOLTAGE)
    V = fmax(V, s->voltage_V);
  if (!(V > 0)) return;
  sim_model m;
  double F1, pl, pv;
  deap__sim_pull_model(mat, s, 1, &m, &F1);
  deap__sim_pull_in_model(&m, F1, &pl, &pv);
  deap__annulus *ann = NULL; /* the frame under the long-term law */
  if (deap__sim_frame_open(&m, 0, &ann, NULL)) return;
  const double l = held_equilibrium(&m, ann, F1, V);
  deap__annulus_free(ann);
  res->long_term_voltage_V = V;
  res->long_term_stretch = l;
  double tau = 0;
  for (int k = 0; k < mat->n_prony; k++) tau = fmax(tau, mat->tau[k]);
  res->long_term_time_s = tau;
  res->long_term_margin[DEAP_LIMIT_PULL_IN] = isfinite(pv) ? 1 - V / pv : NAN;
  if (isfinite(l)) {
    res->long_term_margin[DEAP_LIMIT_RUPTURE] = 1 - l * l / s->rupture_area_stretch;
    res->long_term_margin[DEAP_LIMIT_BREAKDOWN] =
        1 - V * l * l / s->thickness_m / deap_scene_breakdown_field(s, l);
  } else {
    res->long_term_margin[DEAP_LIMIT_PULL_IN] = fmin(res->long_term_margin[DEAP_LIMIT_PULL_IN], 0);
  }
  const int order[3] = {DEAP_LIMIT_PULL_IN, DEAP_LIMIT_RUPTURE, DEAP_LIMIT_BREAKDOWN};
  for (int i = 0; i < 3 && res->long_term_limit < 0; i++)
    if (res->long_term_margin[order[i]] < 0) res->long_term_limit = order[i];
  if (!isfinite(l) && res->long_term_limit < 0) res->long_term_limit = DEAP_LIMIT_PULL_IN;
}

/* ---------- limits along the trajectory ---------- */

/* Long-term stiffness K = -dR/dl of the force balance (relaxed law, no viscous branch). */
static double relaxed_stiffness(const run_ctx *c, const inst *x, int elec) {
  const sim_model *m = c->m;
  double K = m->L0 * m->H0 * m->s_el * x->dpe;
  if (c->ann) K += deap__sim_frame_stiffness(m, c->ann, m->s_el);
  if (x->V > 0) {
    /* F_es ~ l^3 at fixed voltage, ~ l^-5 at fixed charge */
    const double dF = (elec == ELEC_CHARGE ? -5.0 : 3.0) * x->Fes / x->l;
    K -= dF;
  }
  return K;
}

/* K_relaxed: long-term stiffness of the force balance; where it is not positive (the film would
 * creep into pull-in over a long time) the sensitivity uses the instantaneous one. */
void deap__sim_track(tracker *tr, const run_ctx *c, double t_cycle, const inst *x) {
  if (!tr->record) return;
  const int force_phase = c->ph->mech == MECH_FORCE;
  const double K_relaxed = relaxed_stiffness(c, x, c->ph->elec);
  deap_sim_result *r = tr->res;
  const deap_scene *s = tr->s;
  const sim_model *m = tr->m;
  const double l = x->l;
  const double E = x->V * l * l / m->H0;
  double mg[DEAP_N_LIMITS];
  mg[DEAP_LIMIT_RUPTURE] = 1 - l * l / s->rupture_area_stretch;
  mg[DEAP_LIMIT_BREAKDOWN] = 1 - E / deap_scene_breakdown_field(s, l);
  /* Electromechanical stability of the force-controlled balance: the electrostatic softening
   * dF_es/dl must stay below the elastic tangent stiffness (instantaneous response of the kept
   * branches); margin 1 - softening / stiffness is 0 at pull-in (dV/dl = 0 on the equilibrium
   * curve of the no-load film). */
  mg[DEAP_LIMIT_PULL_IN] = NAN;
  int pull_kind = 2;
  double K_instant = NAN;
  if (tr->pull_applies && force_phase) {
    double sg = m->s_el;
    for (int k = 0; k < m->nk; k++) sg += m->g[k];
    double K = m->L0 * m->H0 * sg * x->dpe;
    if (c->ann) K += deap__sim_frame_stiffness(m, c->ann, sg);
    const double soft = (c->ph->elec == ELEC_CHARGE ? -5.0 : 3.0) * x->Fes / l;
    K_instant = K - soft;
    mg[DEAP_LIMIT_PULL_IN] = soft <= 0 ? 1.0 : K > 0 ? 1 - soft / K : -1.0;
    /* where the voltage controls and the equilibrium curve has a pull-in: the voltage margin */
    if (c->ph->elec == ELEC_VOLTAGE && tr->pull_V > 0) {
      mg[DEAP_LIMIT_PULL_IN] = 1 - x->V / tr->pull_V;
      pull_kind = 1;
    }
  }
  if (!isnan(mg[DEAP_LIMIT_PULL_IN]) &&
      (isnan(r->margin[DEAP_LIMIT_PULL_IN]) || mg[DEAP_LIMIT_PULL_IN] < r->margin[DEAP_LIMIT_PULL_IN]))
    r->pull_in_margin_kind = pull_kind;
  const double sig = l * x->P, mx = m->eps * E * E;
  /* Normalised by the stresses present, floored at 1e-3 of the small-strain modulus scale so a
   * free film at zero net tension (root-finding noise around 0) reads 0, not noise. */
  const double floor_Pa = 1e-3 * 2 * fabs(m->C[0]) + 1e-300;
  double tm = (sig - mx) / fmax(fmax(fabs(sig), mx), floor_Pa);
  if (sig == 0 && mx == 0) tm = 1;
  if (c->ann && x->Pp < 0) tm = fmin(tm, -1); /* the annulus slack somewhere: wrinkles */
  if (x->P != x->P_taut) tm = fmin(tm, -1);    /* the active film slack (its stress cut): wrinkles */
  mg[DEAP_LIMIT_TENSION] = tm;
  for (int i = 0; i < DEAP_N_LIMITS; i++) {
    if (isnan(mg[i])) continue;
    if (isnan(r->margin[i]) || mg[i] < r->margin[i]) r->margin[i] = mg[i];
    if (mg[i] < -1e-9 && isnan(r->limit_time_s[i])) r->limit_time_s[i] = t_cycle; /* not rounding */
  }
  if (l > r->stretch_max) r->stretch_max = l;
  if (l < r->stretch_min) r->stretch_min = l;
  if (x->V > r->voltage_max_V) r->voltage_max_V = x->V;
  /* statistics for the error bounds */
  sim_stats *st = tr->st;
  if (tr->have_prev) {
    const double dt = t_cycle - tr->t_prev;
    if (dt > 0) {
      st->sup_rate_Pe = fmax(st->sup_rate_Pe, fabs(x->pe - tr->pe_prev) / dt);
    }
    st->tv_stretch += fabs(l - tr->l_prev);
    st->stretch_time_integral += 0.5 * (l + tr->l_prev) * fmax(dt, 0);
  }
  st->sup_rate_Pe = fmax(st->sup_rate_Pe, fabs(x->dpe * x->v));
  const double pe_lp = tr->pe_lp;
  st->sup_dPe = fmax(st->sup_dPe, fabs(x->pe - pe_lp));
  st->sup_acc = fmax(st->sup_acc, fabs(x->a));
  if (x->P != x->P_taut) { /* the film slack: its stress cut at zero */
    st->slack_stretch_min = st->slack_samples ? fmin(st->slack_stretch_min, l) : l;
    st->slack_samples++;
  }
  if (c->ann && x->Pp < st->frame_compression_Pa) {
    st->frame_compression_Pa = x->Pp;
    st->frame_compression_R_m = x->Pp_R;
    st->frame_compression_dir = x->Pp_dir;
    st->frame_compression_t_s = t_cycle;
  }
  if (m->slack == DEAP_SLACK_NONE && !force_phase) st->compression_min_Pa = fmin(st->compression_min_Pa, x->P);
  st->fes_max = fmax(st->fes_max, x->Fes);
  if (force_phase) {
    const double Vs = fmax(x->V, m->Vh);
    const double dC = 4 * x->Cf / l;
    const double sens = K_relaxed > 0 ? 0.5 * Vs * Vs * dC / K_relaxed
                        : K_instant > 0 ? 0.5 * Vs * Vs * dC / K_instant : INFINITY;
    st->sens_conv = fmax(st->sens_conv, sens);
  }
  tr->l_prev = l;
  tr->t_prev = t_cycle;
  tr->pe_prev = x->pe;
  tr->have_prev = 1;
  /* trajectory out */
  const deap_sim_options *o = tr->o;
  if (o->trajectory || (o->buffer && tr->n_buf < o->buffer_len)) {
    deap_sim_sample smp = {.time_s = t_cycle, .phase = c->ph->role, .stretch = l,
                           .velocity = x->v, .voltage_V = x->V, .charge_C = x->q,
                           .capacitance_F = x->Cf, .field_V_per_m = E, .stress_Pa = x->P,
                           .force_N = x->Fext,
                           .leakage_current_A = x->V / deap__sim_film_rp(m, l)};
    if (o->buffer && tr->n_buf < o->buffer_len) o->buffer[tr->n_buf++] = smp;
    if (o->trajectory && o->trajectory(&smp, o->user_data)) tr->stop = 1;
  }
}

