/* The frame boundary of the simulator (model.md section 3, "Active area inside a passive
 * frame"): the electrode inside a passive annulus of the same film whose outer edge the frame
 * holds at the pre-stretched radius (src/annulus.c solves it). The paper's electrode is a square
 * of side L0 (reference) inside a window the paper does not size; the model takes a disk of the
 * same area, radius A = L0 / sqrt(pi), in a circular window of area L0^2 / r (B = A / sqrt(r)),
 * so capacitance and energies are those of the square; the simulator's edge-force convention
 * (per edge of the square, F = L0 H0 x nominal stress) maps one to one. */
#include "internal.h"
#include "sim_internal.h"

#include <math.h>

#ifndef M_PI
#define M_PI 3.14159265358979323846
#endif

/* Elements of the annulus when it is solved inside the ODE's right-hand side (lumped mass):
 * 8 keeps the capacitance within 2e-4 of the converged mesh (tests/test_annulus.c measures the
 * order) at a quarter of the cost of the default. */
enum { FRAME_ELEMENTS_DYNAMIC = 8 };

int deap__sim_frame_open(const sim_model *m, int dynamic, deap__annulus **out, deap_error *err) {
  *out = NULL;
  if (!m->frame) return DEAP_OK;
  deap__annulus_law L = {.C = {m->C[0], m->C[1], m->C[2]}, .s_el = m->s_el, .P_off = m->P_off,
                         .nk = m->nk, .form = m->form};
  for (int k = 0; k < m->nk; k++) L.g[k] = m->g[k], L.tau[k] = m->tau[k];
  const double A = m->L0 / sqrt(M_PI);
  const deap__annulus_geom g = {.A = A, .B = A / sqrt(m->r), .H0 = m->H0, .eps = m->eps,
                                .stretch0 = m->lp, .passive_scale = 1,
                                .n_elements = m->frame_elements ? m->frame_elements
                                              : dynamic ? FRAME_ELEMENTS_DYNAMIC : 0};
  return deap__annulus_create(&L, &g, out, err);
}

double deap__sim_frame_force(const sim_model *m, const deap__annulus *a) {
  deap__annulus_out o;
  deap__annulus_get(a, &o);
  return m->L0 * m->H0 * o.traction_Pa;
}

double deap__sim_frame_stiffness(const sim_model *m, const deap__annulus *a, double k_el) {
  return m->L0 * m->H0 * deap__annulus_interface_stiffness(a, k_el);
}
