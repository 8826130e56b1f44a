/* The generator cycle of an equibiaxial membrane (model.md section 3), quasi-static (equilibrium
 * root finding, GSL roots) or dynamic (equation of motion, GSL odeiv2), with the QLV internal
 * variables h_k carried through every phase in their differential form
 *   dh_k/dt = -h_k / tau_k + g_k dPe/dt,   P = s_el Pe + P_off + sum_k h_k
 * (s_el = g_inf and P_off = 0 for the full model; folded frozen terms add to both).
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
 *    the film relaxes). */
#include "deapfit/sim.h"
#include "internal.h"
#include "sim_internal.h"

#include <gsl/gsl_errno.h>
#include <gsl/gsl_odeiv2.h>
#include <gsl/gsl_roots.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>

enum { MECH_POSITION = 0, MECH_FORCE = 1 };
enum { ELEC_OFF = 0, ELEC_VOLTAGE = 1, ELEC_CHARGE = 2 };

/* State layout of the ODE (and of the quasi-static stepper). */
enum { Y_L = 0, Y_V = 1, Y_H = 2 };
#define MAX_STATE (2 + 2 * DEAP_MAX_PRONY + 1 + 6)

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

static double smooth(double u) { return u <= 0 ? 0 : u >= 1 ? 1 : u * u * u * (10 + u * (-15 + 6 * u)); }
static double dsmooth(double u) { return (u <= 0 || u >= 1) ? 0 : 30 * u * u * (1 - u) * (1 - u); }
static double d2smooth(double u) {
  return (u <= 0 || u >= 1) ? 0 : 60 * u * (1 - u) * (1 - 2 * u);
}

/* ---------- constitutive pieces ---------- */

/* Equibiaxial Yeoh nominal stress Pe = 2 (l - l^-5) W'(I1), I1 = 2 l^2 + l^-4, and dPe/dl: the
 * same formula as deap_yeoh_stress(DEAP_MODE_EQUIBIAXIAL) (tests/test_sim.c compares them),
 * written out without pow() because it is the inner loop of every phase. */
static double pe(const sim_model *m, double l, double *dpe) {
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

/* Passive ring stretch for an active stretch l (area conserved): r l^2 + (1-r) u^2 = lp^2. */
static double pass_stretch(const sim_model *m, double l, double *du_dl) {
  const double a = (m->lp * m->lp - m->r * l * l) / (1 - m->r);
  if (!(a > 0)) {
    if (du_dl) *du_dl = NAN;
    return NAN;
  }
  const double u = sqrt(a);
  if (du_dl) *du_dl = -m->r * l / ((1 - m->r) * u);
  return u;
}

static double film_rp(const sim_model *m, double l) {
  if (isfinite(m->rho_e)) return m->rho_e * m->H0 / (m->L0 * m->L0 * l * l * l * l);
  return m->Rp;
}

static double cap(const sim_model *m, double l) {
  const double l2 = l * l;
  return m->eps * m->L0 * m->L0 * l2 * l2 / m->H0;
}

/* Electrostatic edge force at film voltage V. */
static double f_es(const sim_model *m, double l, double V) {
  return m->eps * V * V * l * l * l * m->L0 / m->H0;
}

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
  const double pe_lp = pe(m, m->lp, NULL);
  for (int k = 0; k < mat->n_prony; k++) {
    const int act = plan ? plan->prony_action[k] : PRONY_KEEP;
    if (act == PRONY_KEEP) {
      m->g[m->nk] = mat->g[k];
      m->tau[m->nk] = mat->tau[k];
      m->nk++;
    } else if (act == PRONY_FROZEN) {
      /* Frozen over the simulated time from the relaxed state at lp: h_k = g_k (Pe - Pe(lp)). */
      m->s_el += mat->g[k];
      m->P_off -= mat->g[k] * pe_lp;
    } /* relaxed: h_k = 0, the term carries no stress */
  }
  m->frame = s->boundary == DEAP_BOUNDARY_FRAME;
  m->r = s->area_ratio;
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
}

double deap__sim_stiffness_instant(const deap_material *mat, const deap_scene *s, double l) {
  const double C[3] = {mat->C10, mat->C20, mat->C30};
  double dpe;
  deap_yeoh_stress(DEAP_MODE_EQUIBIAXIAL, C, l, NULL, &dpe);
  return s->side_m * s->thickness_m * dpe;
}

/* ---------- the evaluation of forces and rates at one instant ---------- */

typedef struct inst {
  double l, v, a;       /* stretch, rate, acceleration */
  double V, q, Cf;      /* film voltage, charge, capacitance */
  double P;             /* active nominal stress */
  double Pp, u, du;     /* passive stress, stretch, du/dl */
  double Fel, Ffr, Fes, Fag, Fext; /* forces; Fext = agent + weight */
  double I;             /* source current (voltage mode) */
  double dpe, dpe_u;    /* Pe'(l), Pe'(u) */
  double pe, pe_u;
} inst;

typedef struct run_ctx {
  const sim_model *m;
  const phase *ph;
  long rhs;
  int nstate;
  int iq, iw; /* index of q and of the first quadrature */
  double ywork[MAX_STATE], fwork[MAX_STATE], f0work[MAX_STATE];
} run_ctx;

static double sum_h(const double *h, int n) {
  double s = 0;
  for (int k = 0; k < n; k++) s += h[k];
  return s;
}

static void source_voltage(const phase *ph, double t, double *V, double *dV) {
  const double u = ph->T > 0 ? (t - ph->t0) / ph->T : 1;
  *V = ph->V0 + (ph->V1 - ph->V0) * smooth(u);
  *dV = ph->T > 0 ? (ph->V1 - ph->V0) * dsmooth(u) / ph->T : 0;
}

/* Evaluate everything at time t for state y (layout of run_ctx). Position phases take l, v, a
 * from the schedule. */
static void evaluate(const run_ctx *c, double t, const double *y, inst *x) {
  const sim_model *m = c->m;
  const phase *ph = c->ph;
  const double u = ph->T > 0 ? (t - ph->t0) / ph->T : 1;
  if (ph->mech == MECH_POSITION) {
    const double d = ph->l1 - ph->l0;
    x->l = ph->l0 + d * smooth(u);
    x->v = ph->T > 0 ? d * dsmooth(u) / ph->T : 0;
    x->a = ph->T > 0 ? d * d2smooth(u) / (ph->T * ph->T) : 0;
  } else {
    x->l = y[Y_L];
    x->v = y[Y_V];
  }
  const double *h = y + Y_H, *hp = y + Y_H + m->nk;
  x->pe = pe(m, x->l, &x->dpe);
  x->P = m->s_el * x->pe + m->P_off + sum_h(h, m->nk);
  x->Fel = m->L0 * m->H0 * x->P;
  if (m->frame) {
    x->u = pass_stretch(m, x->l, &x->du);
    x->pe_u = pe(m, x->u, &x->dpe_u);
    x->Pp = m->s_el * x->pe_u + m->P_off + sum_h(hp, m->nk);
    x->Ffr = m->L0 * m->H0 * x->Pp * x->l / x->u;
  } else {
    x->u = x->du = x->pe_u = x->dpe_u = x->Pp = x->Ffr = 0;
  }
  x->Cf = cap(m, x->l);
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
  x->Fes = f_es(m, x->l, x->V);
  if (ph->mech == MECH_POSITION) {
    x->Fext = m->M * x->a - x->Ffr + x->Fel - x->Fes;
    x->Fag = x->Fext - m->F_grav;
  } else {
    x->Fag = ph->F0 + (ph->F1 - ph->F0) * smooth(u);
    x->Fext = x->Fag + m->F_grav;
    x->a = m->M > 0 ? (x->Fext + x->Ffr - x->Fel + x->Fes) / m->M : 0;
  }
  const double rp = film_rp(m, x->l);
  x->I = 0;
  if (ph->elec == ELEC_VOLTAGE) {
    const double dC = 4 * x->Cf / x->l * x->v;
    x->I = x->V * dC + x->Cf * dV + (isfinite(rp) ? x->V / rp : 0);
  }
}

/* Right-hand side of the ODE. */
static int rhs(double t, const double y[], double dydt[], void *params) {
  run_ctx *c = params;
  const sim_model *m = c->m;
  c->rhs++;
  inst x;
  evaluate(c, t, y, &x);
  /* Outside the domain (a trial step that collapses the passive ring): GSL_FAILURE makes the
   * evolver retry with a smaller step, GSL_EBADFUNC would abort. */
  if (!isfinite(x.Fel) || (m->frame && !isfinite(x.u))) return GSL_FAILURE;
  dydt[Y_L] = x.v;
  dydt[Y_V] = x.a;
  const double dpedt = x.dpe * x.v;
  const double dudt = m->frame ? x.du * x.v : 0;
  for (int k = 0; k < m->nk; k++) {
    dydt[Y_H + k] = -y[Y_H + k] / m->tau[k] + m->g[k] * dpedt;
    if (m->frame)
      dydt[Y_H + m->nk + k] = -y[Y_H + m->nk + k] / m->tau[k] + m->g[k] * x.dpe_u * dudt;
  }
  const double rp = film_rp(m, x.l);
  const double leak = isfinite(rp) ? x.V * x.V / rp : 0;
  if (c->iq >= 0) dydt[c->iq] = c->ph->elec == ELEC_CHARGE && isfinite(rp) ? -x.V / rp : 0;
  const int w = c->iw;
  const double two_l0 = 2 * m->L0;
  dydt[w + 0] = two_l0 * x.Fext * x.v;                 /* work of the load */
  const double conv = -two_l0 * x.Fes * x.v;            /* mechanical -> electrical */
  dydt[w + 1] = c->ph->role == 1 ? conv : 0;
  dydt[w + 2] = c->ph->role == 1 ? 0 : conv;            /* actuation phases */
  double dis = two_l0 * m->L0 * m->H0 * sum_h(y + Y_H, m->nk) * x.v;
  if (m->frame) dis -= two_l0 * m->L0 * m->H0 * sum_h(y + Y_H + m->nk, m->nk) * x.l / x.u * x.v;
  dydt[w + 3] = dis;
  dydt[w + 4] = leak;
  dydt[w + 5] = m->Re * x.I * x.I;
  return GSL_SUCCESS;
}

/* Jacobian by forward differences of the right-hand side (small system, called rarely by the
 * implicit steppers). */
static int jac(double t, const double y[], double *dfdy, double dfdt[], void *params) {
  run_ctx *c = params;
  const int n = c->nstate;
  double *y1 = c->ywork, *f1 = c->fwork, *f0 = c->f0work;
  int rc = rhs(t, y, f0, params);
  if (rc) return rc;
  memcpy(y1, y, (size_t)n * sizeof *y1);
  for (int j = 0; j < n; j++) {
    const double h = 1e-7 * (fabs(y[j]) + (j == Y_L ? 1.0 : j == Y_V ? 1e-3 : 1e-9));
    y1[j] = y[j] + h;
    rc = rhs(t, y1, f1, params);
    if (rc) return rc;
    for (int i = 0; i < n; i++) dfdy[i * n + j] = (f1[i] - f0[i]) / h;
    y1[j] = y[j];
  }
  const double ht = 1e-7 * (fabs(t) + 1e-3);
  rc = rhs(t + ht, y, f1, params);
  if (rc) return rc;
  for (int i = 0; i < n; i++) dfdt[i] = (f1[i] - f0[i]) / ht;
  return GSL_SUCCESS;
}

/* ---------- integrators as a descriptor table ---------- */

static const deap_integrator_desc integrators[] = {
    {.name = "explicit", .gsl_name = "rk8pd", .implicit = 0},
    {.name = "rk8pd", .gsl_name = "rk8pd", .implicit = 0},
    {.name = "rkf45", .gsl_name = "rkf45", .implicit = 0},
    {.name = "implicit", .gsl_name = "msbdf", .implicit = 1},
    {.name = "msbdf", .gsl_name = "msbdf", .implicit = 1},
    {.name = "bsimp", .gsl_name = "bsimp", .implicit = 1},
    {.name = "rk4imp", .gsl_name = "rk4imp", .implicit = 1},
};

const deap_integrator_desc *deap_integrator_get(const char *name) {
  if (!name) name = "explicit";
  for (size_t i = 0; i < sizeof integrators / sizeof integrators[0]; i++)
    if (strcasecmp(name, integrators[i].name) == 0) return &integrators[i];
  return NULL;
}

static const gsl_odeiv2_step_type *gsl_step(const char *gsl_name) {
  if (strcmp(gsl_name, "rk8pd") == 0) return gsl_odeiv2_step_rk8pd;
  if (strcmp(gsl_name, "rkf45") == 0) return gsl_odeiv2_step_rkf45;
  if (strcmp(gsl_name, "msbdf") == 0) return gsl_odeiv2_step_msbdf;
  if (strcmp(gsl_name, "bsimp") == 0) return gsl_odeiv2_step_bsimp;
  return gsl_odeiv2_step_rk4imp;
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
                            .samples_per_phase = 100,
                            .trajectory = NULL,
                            .user_data = NULL,
                            .buffer = NULL,
                            .buffer_len = 0};
}

const char *deap_limit_name(int limit) {
  static const char *const names[DEAP_N_LIMITS] = {"rupture", "breakdown", "pull-in",
                                                   "loss-of-tension"};
  return limit >= 0 && limit < DEAP_N_LIMITS ? names[limit] : "none";
}

/* ---------- pull-in ---------- */

typedef struct pull_ctx {
  const sim_model *m;
  double F1; /* agent force at the end of the active phase (weight excluded) */
} pull_ctx;

/* G(l) = F_el - F_frame - F_ext with the static (folded) elastic law; V^2 = G H0 / (eps L0 l^3). */
static double pull_G(const pull_ctx *p, double l, double *dG) {
  const sim_model *m = p->m;
  double dpe;
  const double P = m->s_el * pe(m, l, &dpe) + m->P_off;
  double G = m->L0 * m->H0 * P - p->F1 - m->F_grav;
  double d = m->L0 * m->H0 * m->s_el * dpe;
  if (m->frame) {
    double du;
    const double u = pass_stretch(m, l, &du);
    double dpeu;
    const double Pp = m->s_el * pe(m, u, &dpeu) + m->P_off;
    G -= m->L0 * m->H0 * Pp * l / u;
    d -= m->L0 * m->H0 * (m->s_el * dpeu * du * l / u + Pp * (1 / u - l * du / (u * u)));
  }
  if (dG) *dG = d;
  return G;
}

static double pull_N(double l, void *params) {
  double dG;
  const double G = pull_G(params, l, &dG);
  return dG * l - 3 * G;
}

/* The model a pull-in estimate uses: terms slower than the active phase frozen, faster relaxed. */
static void pull_model(const deap_material *mat, const deap_scene *s, sim_model *m, double *F1) {
  sim_plan plan = {.inertia = 0, .leakage = 0, .gravity = 1};
  const double Ta = s->phase_fraction[1] / s->frequency_Hz;
  for (int k = 0; k < mat->n_prony; k++)
    plan.prony_action[k] = mat->tau[k] >= Ta ? PRONY_FROZEN : PRONY_RELAXED;
  deap__sim_model(mat, s, &plan, m);
  /* The force that held the relaxed film at lp (long-term law g_inf Pe). */
  const double rel = deap_material_g_inf(mat) * pe(m, m->lp, NULL);
  *F1 = s->boundary == DEAP_BOUNDARY_FRAME ? 0.0 : m->L0 * m->H0 * rel;
}

static int pull_in_model(const sim_model *m, double F1, double *stretch, double *voltage) {
  pull_ctx p = {.m = m, .F1 = F1};
  *stretch = *voltage = NAN;
  double lo = m->lp * (1 + 1e-9);
  double hi = 20 * m->lp;
  if (m->frame) hi = fmin(hi, m->lp / sqrt(m->r) * (1 - 1e-9));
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
  deap_gsl_quiet();
  const int rc = deap_scene_validate(s, err);
  if (rc) return rc;
  sim_model m;
  double F1;
  pull_model(mat, s, &m, &F1);
  return pull_in_model(&m, F1, stretch, voltage);
}

/* ---------- limits along the trajectory ---------- */

typedef struct tracker {
  const deap_scene *s;
  const sim_model *m;
  double pull_V;           /* pull-in voltage (NAN: none) */
  int pull_applies;
  deap_sim_result *res;
  sim_stats *st;
  int record;              /* 1 during the reported cycle */
  double l_prev, t_prev, pe_prev, pe_u_prev;
  int have_prev;
  const deap_sim_options *o;
  size_t n_buf;
  int stop;
  double pe_lp;            /* Pe(lp) */
} tracker;

/* K_relaxed: long-term stiffness of the force balance; where it is not positive (the film would
 * creep into pull-in over a long time) the sensitivity uses the instantaneous one. */
static void track(tracker *tr, const run_ctx *c, double t_cycle, const inst *x, int force_phase,
                  double K_relaxed) {
  if (!tr->record) return;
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
  double K_instant = NAN;
  if (tr->pull_applies && force_phase) {
    double sg = m->s_el;
    for (int k = 0; k < m->nk; k++) sg += m->g[k];
    double K = m->L0 * m->H0 * sg * x->dpe;
    if (m->frame) {
      const double u = x->u, du = x->du;
      K -= m->L0 * m->H0 * (sg * x->dpe_u * du * l / u + x->Pp * (1 / u - l * du / (u * u)));
    }
    const double soft = (c->ph->elec == ELEC_CHARGE ? -5.0 : 3.0) * x->Fes / l;
    K_instant = K - soft;
    mg[DEAP_LIMIT_PULL_IN] = soft <= 0 ? 1.0 : K > 0 ? 1 - soft / K : -1.0;
  }
  const double sig = l * x->P, mx = m->eps * E * E;
  /* Normalised by the stresses present, floored at 1e-3 of the small-strain modulus scale so a
   * free film at zero net tension (root-finding noise around 0) reads 0, not noise. */
  const double floor_Pa = 1e-3 * 2 * fabs(m->C[0]) + 1e-300;
  double tm = (sig - mx) / fmax(fmax(fabs(sig), mx), floor_Pa);
  if (sig == 0 && mx == 0) tm = 1;
  if (m->frame) {
    const double sp = x->u * x->Pp;
    if (sp < 0) tm = fmin(tm, -1);
  }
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
      if (m->frame) st->sup_rate_Pe = fmax(st->sup_rate_Pe, fabs(x->pe_u - tr->pe_u_prev) / dt);
    }
    st->tv_stretch += fabs(l - tr->l_prev);
  }
  st->sup_rate_Pe = fmax(st->sup_rate_Pe, fabs(x->dpe * x->v));
  const double pe_lp = tr->pe_lp;
  st->sup_dPe = fmax(st->sup_dPe, fabs(x->pe - pe_lp));
  if (m->frame) st->sup_dPe = fmax(st->sup_dPe, fabs(x->pe_u - pe_lp));
  st->sup_acc = fmax(st->sup_acc, fabs(x->a));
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
  tr->pe_u_prev = x->pe_u;
  tr->have_prev = 1;
  /* trajectory out */
  const deap_sim_options *o = tr->o;
  if (o->trajectory || (o->buffer && tr->n_buf < o->buffer_len)) {
    deap_sim_sample smp = {.time_s = t_cycle, .phase = c->ph->role, .stretch = l,
                           .velocity = x->v, .voltage_V = x->V, .charge_C = x->q,
                           .capacitance_F = x->Cf, .field_V_per_m = E, .stress_Pa = x->P,
                           .force_N = x->Fext};
    if (o->buffer && tr->n_buf < o->buffer_len) o->buffer[tr->n_buf++] = smp;
    if (o->trajectory && o->trajectory(&smp, o->user_data)) tr->stop = 1;
  }
}

/* Long-term stiffness K = -dR/dl of the force balance (relaxed law, no viscous branch). */
static double relaxed_stiffness(const sim_model *m, const inst *x, int elec) {
  double K = m->L0 * m->H0 * m->s_el * x->dpe;
  if (m->frame) {
    const double l = x->l, u = x->u, du = x->du;
    K -= m->L0 * m->H0 * (m->s_el * x->dpe_u * du * l / u + x->Pp * (1 / u - l * du / (u * u)));
  }
  if (x->V > 0) {
    /* F_es ~ l^3 at fixed voltage, ~ l^-5 at fixed charge */
    const double dF = (elec == ELEC_CHARGE ? -5.0 : 3.0) * x->Fes / x->l;
    K -= dF;
  }
  return K;
}

/* ---------- the quasi-static stepper ---------- */

typedef struct qs_res_ctx {
  const run_ctx *c;
  double t;
  const double *y0;    /* state at the previous step */
  double l_prev;
  double a_h[DEAP_MAX_PRONY], b_h[DEAP_MAX_PRONY];
  double pe_prev, pe_u_prev;
  double q_new;        /* charge at the new step (charge mode) */
  double *y1;          /* scratch state at the trial stretch */
  long *evals;
} qs_res_ctx;

/* State at the trial stretch l: QLV recursion (exact for Pe linear in time over the step). */
static void qs_state(qs_res_ctx *q, double l, double *y1) {
  const sim_model *m = q->c->m;
  const int n = q->c->nstate;
  memcpy(y1, q->y0, (size_t)n * sizeof *y1);
  y1[Y_L] = l;
  const double dpe = pe(m, l, NULL) - q->pe_prev;
  double dpeu = 0;
  if (m->frame) dpeu = pe(m, pass_stretch(m, l, NULL), NULL) - q->pe_u_prev;
  for (int k = 0; k < m->nk; k++) {
    y1[Y_H + k] = q->a_h[k] * q->y0[Y_H + k] + q->b_h[k] * dpe;
    if (m->frame) y1[Y_H + m->nk + k] = q->a_h[k] * q->y0[Y_H + m->nk + k] + q->b_h[k] * dpeu;
  }
  if (q->c->iq >= 0) y1[q->c->iq] = q->q_new;
}

/* Net outward force R(l) = F_ext + F_frame - F_el + F_es and its derivative. */
static void qs_residual(qs_res_ctx *q, double l, double *R, double *dR) {
  const sim_model *m = q->c->m;
  (*q->evals)++;
  if (l <= 0 || (m->frame && !(m->lp * m->lp - m->r * l * l > 0))) {
    *R = NAN;
    if (dR) *dR = NAN;
    return;
  }
  qs_state(q, l, q->y1);
  inst x;
  evaluate(q->c, q->t, q->y1, &x);
  *R = x.Fext + x.Ffr - x.Fel + x.Fes;
  if (dR) {
    double sb = m->s_el;
    for (int k = 0; k < m->nk; k++) sb += q->b_h[k];
    double d = -m->L0 * m->H0 * sb * x.dpe;
    if (m->frame) {
      const double u = x.u, du = x.du;
      d += m->L0 * m->H0 * (sb * x.dpe_u * du * l / u + x.Pp * (1 / u - l * du / (u * u)));
    }
    if (x.V > 0) d += (q->c->ph->elec == ELEC_CHARGE ? -5.0 : 3.0) * x.Fes / l;
    *dR = d;
  }
}

static double qs_f(double l, void *p) {
  double R;
  qs_residual(p, l, &R, NULL);
  return R;
}
static double qs_df(double l, void *p) {
  double R, dR;
  qs_residual(p, l, &R, &dR);
  return dR;
}
static void qs_fdf(double l, void *p, double *R, double *dR) { qs_residual(p, l, R, dR); }

/* Equilibrium stretch near guess: Newton (GSL), then a bracketed Brent fallback on the stable
 * branch (R decreasing). Returns 0 or DEAP_EUNSTABLE when no stable equilibrium exists. */
static int qs_solve(qs_res_ctx *q, gsl_root_fdfsolver *nw, gsl_root_fsolver *br, double guess,
                    double *out) {
  gsl_function_fdf FDF = {.f = qs_f, .df = qs_df, .fdf = qs_fdf, .params = q};
  gsl_root_fdfsolver_set(nw, &FDF, guess);
  double x = guess;
  int ok = 0;
  for (int it = 0; it < 50; it++) {
    if (gsl_root_fdfsolver_iterate(nw) != GSL_SUCCESS) break;
    const double x0 = x;
    x = gsl_root_fdfsolver_root(nw);
    if (!isfinite(x)) break;
    if (gsl_root_test_delta(x, x0, 0, 1e-14) == GSL_SUCCESS) {
      ok = 1;
      break;
    }
  }
  if (ok) {
    double R, dR;
    qs_residual(q, x, &R, &dR);
    if (dR < 0 && fabs(x - guess) < 0.5 * guess) {
      *out = x;
      return DEAP_OK;
    }
  }
  /* Bracket: R(guess) sign tells the direction of motion. */
  double R0 = qs_f(guess, q);
  if (!isfinite(R0)) return DEAP_EUNSTABLE;
  if (R0 == 0) {
    *out = guess;
    return DEAP_OK;
  }
  const double dir = R0 > 0 ? 1 : -1;
  double a = guess, Ra = R0, b = guess;
  for (int i = 1; i <= 80; i++) {
    b = guess * pow(1 + 0.02 * i, dir);
    if (b < 1e-3) break;
    const double Rb = qs_f(b, q);
    if (!isfinite(Rb)) break;
    if ((Ra > 0) != (Rb > 0)) {
      gsl_function F = {.function = qs_f, .params = q};
      double lo = fmin(a, b), hi = fmax(a, b);
      gsl_root_fsolver_set(br, &F, lo, hi);
      double root = 0.5 * (lo + hi);
      for (int it = 0; it < 200; it++) {
        if (gsl_root_fsolver_iterate(br)) break;
        root = gsl_root_fsolver_root(br);
        if (gsl_root_test_interval(gsl_root_fsolver_x_lower(br), gsl_root_fsolver_x_upper(br), 0,
                                   1e-14) == GSL_SUCCESS)
          break;
      }
      *out = root;
      return DEAP_OK;
    }
    a = b;
    Ra = Rb;
  }
  return DEAP_EUNSTABLE;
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

static double elastic_energy(const sim_model *m, double l) {
  const double I1 = 2 * l * l + 1 / (l * l * l * l);
  double E = m->V0 * (m->s_el * deap_yeoh_energy(m->C, I1) + 2 * m->P_off * l);
  if (m->frame) {
    const double u = pass_stretch(m, l, NULL);
    const double p0H0 = m->L0 * m->L0 * (1 - m->r) / m->r * m->H0;
    const double I1u = 2 * u * u + 1 / (u * u * u * u);
    E += p0H0 * (m->s_el * deap_yeoh_energy(m->C, I1u) + 2 * m->P_off * u);
  }
  return E;
}

int deap__sim_run(const sim_model *m_in, const deap_material *mat, const deap_scene *s,
                  const deap_sim_options *o, int quasi_static, deap_sim_result *res,
                  sim_stats *st, deap_error *err) {
  if (m_in->M <= 0) quasi_static = 1;
  sim_model mm = *m_in;
  if (quasi_static) mm.M = mm.mass = 0; /* no inertia, no kinetic energy (the weight stays) */
  const sim_model *m = &mm;
  memset(st, 0, sizeof *st);
  res->completed = 0;
  res->stretch_max = -INFINITY;
  res->stretch_min = INFINITY;
  res->voltage_max_V = 0;
  for (int i = 0; i < DEAP_N_LIMITS; i++) res->margin[i] = res->limit_time_s[i] = NAN;
  res->steps = res->rhs_evals = 0;
  res->n_samples = 0;

  phase ph[3];
  build_phases(m, ph);
  run_ctx c = {.m = m, .ph = &ph[0], .rhs = 0};
  c.nstate = Y_H + (m->frame ? 2 : 1) * m->nk;
  c.iq = c.nstate++;
  c.iw = c.nstate;
  c.nstate += 6;
  double y[MAX_STATE] = {0};
  y[Y_L] = m->lp;

  /* Pull-in of this scene (the margin uses it in force-controlled phases). */
  double pl, pv, F1pull;
  sim_model pm;
  pull_model(mat, s, &pm, &F1pull);
  pull_in_model(&pm, F1pull, &pl, &pv);
  res->pull_in_stretch = pl;
  res->pull_in_voltage_V = pv;

  tracker tr = {.s = s, .m = m, .pull_V = pv, .pull_applies = m->boundary != DEAP_BOUNDARY_PRESCRIBED,
                .res = res, .st = st, .o = o, .pe_lp = pe(m, m->lp, NULL)};

  /* The force that held the relaxed film at lp (weight excluded). */
  inst x0;
  const phase hold = {.mech = MECH_FORCE, .elec = ELEC_OFF, .T = 1};
  c.ph = &hold;
  evaluate(&c, 0, y, &x0);
  c.ph = &ph[0];
  const double F_hold = x0.Fel - x0.Ffr - (m->actuation == DEAP_ACTUATION_ELECTRICAL ? m->F_grav : 0);

  const deap_integrator_desc *id = deap_integrator_get(o->integrator);
  if (!id) return DEAP_FAIL(err, DEAP_EINVAL, "unknown integrator \"%s\"", o->integrator);
  res->integrator = quasi_static ? "none" : id->name;

  gsl_root_fdfsolver *nw = gsl_root_fdfsolver_alloc(gsl_root_fdfsolver_newton);
  gsl_root_fsolver *br = gsl_root_fsolver_alloc(gsl_root_fsolver_brent);
  if (!nw || !br) {
    gsl_root_fdfsolver_free(nw);
    gsl_root_fsolver_free(br);
    return DEAP_FAIL(err, DEAP_ENOMEM, "out of memory");
  }
  int rc = DEAP_OK;
  const int cycles = o->cycles > 0 ? o->cycles : 1;
  double E_el0 = 0, KE0 = 0;
  long evals = 0;
  const int nqs = o->qs_steps > 1 ? o->qs_steps : 2;
  const int nsm = o->samples_per_phase > 1 ? o->samples_per_phase : 2;

  for (int cyc = 0; cyc < cycles && rc == DEAP_OK; cyc++) {
    const int last = cyc == cycles - 1;
    tr.record = last;
    if (last) {
      for (int w = 0; w < 6; w++) y[c.iw + w] = 0;
      E_el0 = elastic_energy(m, y[Y_L]);
      KE0 = m->mass * m->L0 * m->L0 * y[Y_V] * y[Y_V];
      tr.have_prev = 0;
    }
    for (int p = 0; p < 3 && rc == DEAP_OK; p++) {
      phase *P = &ph[p];
      c.ph = P;
      /* Events at the start of a phase. */
      if (P->mech == MECH_POSITION) {
        if (p == 2 || (p == 1 && m->actuation == DEAP_ACTUATION_MECHANICAL)) P->l0 = y[Y_L];
        /* Switching to position control stops the edge: the load absorbs its kinetic energy. */
        y[c.iw] -= m->mass * m->L0 * m->L0 * y[Y_V] * y[Y_V];
        y[Y_V] = 0;
      }
      if (P->elec == ELEC_CHARGE) y[c.iq] = cap(m, y[Y_L]) * m->Vh;
      else y[c.iq] = 0;
      if (P->mech == MECH_FORCE) {
        if (m->actuation == DEAP_ACTUATION_ELECTRICAL) {
          P->F0 = P->F1 = F_hold;
        } else {
          /* Start in balance at the current stretch with the voltage on. */
          inst xs;
          P->F0 = 0;
          P->F1 = 0;
          evaluate(&c, P->t0, y, &xs);
          P->F0 = xs.Fel - xs.Ffr - xs.Fes - m->F_grav;
          P->F1 = F_hold;
        }
      }
      if (p == 1) {
        inst xs;
        evaluate(&c, P->t0, y, &xs);
        if (last) {
          res->capacitance_max_F = xs.Cf;
          res->charge_moved_C = xs.q;
        }
      }
      if (quasi_static) {
        /* Quasi-static: march the phase in nqs steps. */
        const double dt = P->T / nqs;
        qs_res_ctx q = {.c = &c, .evals = &evals};
        double y1[MAX_STATE];
        q.y1 = y1;
        for (int k = 0; k < m->nk; k++) {
          const double x = dt / m->tau[k];
          q.a_h[k] = exp(-x);
          q.b_h[k] = -m->g[k] * expm1(-x) / x;
        }
        inst x;
        evaluate(&c, P->t0, y, &x);
        track(&tr, &c, P->t0, &x, P->mech == MECH_FORCE, relaxed_stiffness(m, &x, P->elec));
        double l_back1 = y[Y_L], l_back2 = y[Y_L];
        for (int n = 1; n <= nqs && rc == DEAP_OK; n++) {
          const double t = P->t0 + n * dt;
          double ynew[MAX_STATE];
          q.t = t;
          q.y0 = y;
          q.l_prev = y[Y_L];
          q.pe_prev = x.pe;
          q.pe_u_prev = x.pe_u;
          q.q_new = y[c.iq];
          if (P->elec == ELEC_CHARGE && (isfinite(m->Rp) || isfinite(m->rho_e)))
            q.q_new = y[c.iq] * exp(-dt / (film_rp(m, y[Y_L]) * x.Cf));
          double lnew;
          if (P->mech == MECH_POSITION) {
            const double u = (double)n / nqs;
            lnew = P->l0 + (P->l1 - P->l0) * smooth(u);
          } else {
            rc = qs_solve(&q, nw, br, y[Y_L], &lnew);
            if (rc) {
              if (last) {
                res->limit_time_s[DEAP_LIMIT_PULL_IN] = t;
                res->margin[DEAP_LIMIT_PULL_IN] = fmin(isnan(res->margin[DEAP_LIMIT_PULL_IN]) ? 0 : res->margin[DEAP_LIMIT_PULL_IN], 0);
              }
              deap_fail(err, DEAP_EUNSTABLE, NULL, 0, 0, NULL,
                        "no stable equilibrium in the %s phase at t = %.6g s (stretch %.6g, "
                        "voltage %.6g V): electromechanical instability",
                        p == 0 ? "stretch" : p == 1 ? "active" : "return", t, y[Y_L], x.V);
              break;
            }
          }
          qs_state(&q, lnew, ynew);
          inst xn;
          evaluate(&c, t, ynew, &xn);
          if (n == 1 && P->mech == MECH_FORCE && p > 0 && tr.record) {
            /* a voltage step under force control: the film jumps; with inertia it would ring
             * about the new equilibrium with up to this amplitude */
            const double Vs = fmax(fmax(x.V, xn.V), m->Vh);
            st->ring_J += 2 * fabs(lnew - x.l) * 0.5 * Vs * Vs * 4 * fmax(x.Cf / x.l, xn.Cf / xn.l);
          }
          /* quadratures over the step: work and dissipation by the trapezoid rule, conversion
           * exact at constant voltage (1/2 V^2 dC) and constant charge (q q' / 2 d(1/C)) */
          const double dl = xn.l - x.l;
          const double two_l0 = 2 * m->L0;
          ynew[c.iw + 0] = y[c.iw + 0] + two_l0 * 0.5 * (x.Fext + xn.Fext) * dl;
          double conv;
          if (P->elec == ELEC_VOLTAGE)
            conv = 0.25 * (x.V * x.V + xn.V * xn.V) * (x.Cf - xn.Cf);
          else if (P->elec == ELEC_CHARGE)
            conv = 0.5 * x.q * xn.q * (1 / xn.Cf - 1 / x.Cf);
          else
            conv = 0;
          if (P->role == 1) ynew[c.iw + 1] = y[c.iw + 1] + conv;
          else ynew[c.iw + 2] = y[c.iw + 2] + conv;
          double dis = two_l0 * m->L0 * m->H0 * 0.5 * (sum_h(y + Y_H, m->nk) + sum_h(ynew + Y_H, m->nk)) * dl;
          if (m->frame) {
            const double du = xn.u - x.u;
            const double p0H0 = m->L0 * m->L0 * (1 - m->r) / m->r * m->H0;
            dis += 2 * p0H0 * 0.5 * (sum_h(y + Y_H + m->nk, m->nk) + sum_h(ynew + Y_H + m->nk, m->nk)) * du;
          }
          ynew[c.iw + 3] = y[c.iw + 3] + dis;
          const double rp0 = film_rp(m, x.l), rp1 = film_rp(m, xn.l);
          const double lk0 = isfinite(rp0) ? x.V * x.V / rp0 : 0;
          const double lk1 = isfinite(rp1) ? xn.V * xn.V / rp1 : 0;
          ynew[c.iw + 4] = y[c.iw + 4] + 0.5 * (lk0 + lk1) * dt;
          double Iq = 0;
          if (P->elec == ELEC_VOLTAGE) {
            const double lkI = isfinite(rp1) ? 0.5 * (x.V / rp0 + xn.V / rp1) : 0;
            Iq = (xn.q - x.q) / dt + lkI;
          }
          ynew[c.iw + 5] = y[c.iw + 5] + m->Re * Iq * Iq * dt;
          ynew[Y_V] = P->mech == MECH_FORCE ? dl / dt : xn.v;
          memcpy(y, ynew, (size_t)c.nstate * sizeof *y);
          x = xn;
          if (P->mech == MECH_FORCE) {
            /* rate and acceleration from differences (the inertia bound uses them) */
            x.v = ynew[Y_V];
            x.a = n >= 2 ? (x.l - 2 * l_back1 + l_back2) / (dt * dt) : 0;
          }
          l_back2 = l_back1;
          l_back1 = x.l;
          track(&tr, &c, t, &x, P->mech == MECH_FORCE, relaxed_stiffness(m, &x, P->elec));
          if (tr.stop) rc = DEAP_EINVAL;
        }
        res->steps += nqs;
      } else {
        /* Dynamic: GSL odeiv2 driver over the phase, sampled nsm times. */
        gsl_odeiv2_system sys = {.function = rhs, .jacobian = jac, .dimension = (size_t)c.nstate,
                                 .params = &c};
        double scale[MAX_STATE];
        const double Pscale = fmax(fabs(pe(m, fmax(m->lmax, m->lp * 1.1), NULL)), 1.0);
        const double Cmax = cap(m, fmax(m->lmax, m->lp));
        const double Vs = fmax(m->Vh, m->Vact);
        const double Escale = fmax(0.5 * Cmax * Vs * Vs, 1e-30);
        scale[Y_L] = 1;
        scale[Y_V] = fmax(fabs(m->lmax - m->lp) / P->T, 1e-3 / P->T);
        for (int k = Y_H; k < c.iq; k++) scale[k] = Pscale;
        scale[c.iq] = Cmax * Vs;
        for (int w = 0; w < 6; w++) scale[c.iw + w] = Escale;
        const gsl_odeiv2_step_type *T = gsl_step(id->gsl_name);
        const double h0 = fmin(P->T / nsm, 1e-3 * P->T);
        gsl_odeiv2_driver *d = gsl_odeiv2_driver_alloc_scaled_new(&sys, T, h0, o->atol, o->rtol, 1.0, 0.0, scale);
        if (!d) {
          rc = DEAP_FAIL(err, DEAP_ENOMEM, "cannot allocate the ODE driver");
          break;
        }
        gsl_odeiv2_driver_set_nmax(d, 20000000UL);
        double t = P->t0;
        inst x;
        evaluate(&c, t, y, &x);
        track(&tr, &c, t, &x, P->mech == MECH_FORCE, relaxed_stiffness(m, &x, P->elec));
        for (int n = 1; n <= nsm; n++) {
          const double ti = P->t0 + P->T * n / nsm;
          const int g = gsl_odeiv2_driver_apply(d, &t, ti, y);
          res->steps += (long)d->n;
          if (g != GSL_SUCCESS) {
            rc = deap_fail(err, g == GSL_EMAXITER ? DEAP_ENOCONV : DEAP_ESOLVER, NULL, 0, 0, NULL,
                           "ODE integrator %s failed in phase %d at t = %.6g s: %s", id->name, p,
                           t, gsl_strerror(g));
            break;
          }
          evaluate(&c, t, y, &x);
          track(&tr, &c, t, &x, P->mech == MECH_FORCE, relaxed_stiffness(m, &x, P->elec));
          if (tr.stop) {
            rc = DEAP_EINVAL;
            break;
          }
        }
        gsl_odeiv2_driver_free(d);
        if (P->mech == MECH_POSITION) {
          y[Y_L] = P->l1;
          y[Y_V] = 0;
        }
      }
      if (rc) break;
      if (p == 1 && last) {
        inst xe;
        evaluate(&c, P->t0 + P->T, y, &xe);
        res->capacitance_min_F = xe.Cf;
        res->charge_moved_C = m->cycle == DEAP_CYCLE_CONSTANT_CHARGE ? res->charge_moved_C
                                                                       : res->charge_moved_C - xe.q;
      }
    }
  }
  res->rhs_evals = c.rhs + evals;
  res->n_samples = tr.n_buf;
  gsl_root_fdfsolver_free(nw);
  gsl_root_fsolver_free(br);
  if (tr.stop && rc == DEAP_EINVAL) return DEAP_FAIL(err, DEAP_EINVAL, "stopped by the trajectory callback");

  /* Cycle ledger (the last cycle). */
  const int w = c.iw;
  res->work_in_J = y[w + 0];
  res->energy_converted_J = y[w + 1];
  res->actuation_energy_J = y[w + 2];
  res->dissipated_J = y[w + 3];
  res->leakage_loss_J = y[w + 4];
  res->series_loss_J = y[w + 5];
  res->losses_J = res->leakage_loss_J + res->series_loss_J;
  res->energy_harvested_J = res->energy_converted_J - res->losses_J;
  res->elastic_change_J = elastic_energy(m, y[Y_L]) - E_el0;
  res->kinetic_change_J = m->mass * m->L0 * m->L0 * y[Y_V] * y[Y_V] - KE0;
  res->energy_balance_residual_J = res->work_in_J - (res->energy_converted_J + res->actuation_energy_J +
                                                     res->dissipated_J + res->elastic_change_J +
                                                     res->kinetic_change_J);
  res->period_s = m->T[0] + m->T[1] + m->T[2];
  res->mass_for_density_kg = deap_scene_film_mass(s);
  res->energy_density_J_per_kg = res->energy_harvested_J / res->mass_for_density_kg;
  res->power_W = res->energy_harvested_J / res->period_s;
  st->time_on = m->T[1] + (m->actuation == DEAP_ACTUATION_ELECTRICAL ? m->T[0] : 0);
  res->completed = rc == DEAP_OK;
  /* first and binding limits */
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
  return rc;
}
