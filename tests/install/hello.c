/* Built against the installed deapfit by test_install: prints the linked library's version after
 * a generator cycle simulated through the public API only (opaque handles and getters). */
#include <deapfit/deapfit.h>
#include <stdio.h>
#include <string.h>

/* The default scene on a one-term VHB-like material (the synthetic fit's values, rounded); the
 * capacitance at the start of the active phase must be the scene's e0 er L0^2 l^4 / H0 at the
 * peak stretch, to 1e-3 (the moving mass overshoots lmax by a few 1e-6). */
static int simulate_ok(void) {
  deap_material mat;
  memset(&mat, 0, sizeof mat);
  mat.C10 = 35e3;
  mat.C20 = -250;
  mat.C30 = 6;
  mat.n_prony = 1;
  mat.g[0] = 0.23;
  mat.tau[0] = 4;
  deap_scene scene;
  deap_scene_default(&scene);
  deap_error err;
  deap_error_clear(&err);
  deap_sim_result *r = deap_sim_result_alloc();
  if (!r) return 0;
  const int rc = deap_simulate(&mat, &scene, NULL, r, &err);
  const double lmax = deap_sim_result_value(r, DEAP_SIM_STRETCH_MAX);
  const double cmax = deap_sim_result_value(r, DEAP_SIM_CAPACITANCE_MAX_F);
  const double c_oracle = deap_scene_capacitance(&scene, lmax);
  const int ok = rc == 0 && deap_sim_result_completed(r) && lmax > 1 &&
                 (cmax > c_oracle ? cmax - c_oracle : c_oracle - cmax) <= 1e-3 * c_oracle &&
                 deap_sim_result_value(r, DEAP_SIM_ENERGY_CONVERTED_J) > 0 &&
                 deap_sim_result_n_items(r) > 0 && deap_sim_result_item(r, 0) != NULL &&
                 deap_sim_result_warnings(r) != NULL;
  if (!ok)
    fprintf(stderr, "hello.c: simulate rc %d (%s), stretch_max %g, Cmax %g F vs %g F\n", rc,
            err.message, lmax, cmax, c_oracle);
  deap_sim_result_free(r);
  deap_sim_result_free(NULL);
  return ok;
}

int main(void) {
  deap_params *p = deap_params_alloc();
  double cov[1];
  size_t needed = 1;
  /* an empty parameter set: no fitted parameters, no covariance */
  const int ok = p && deap_params_count(p) == 0 &&
                 deap_params_covariance(p, cov, 1, &needed) == DEAP_EDATA && needed == 0;
  deap_params_free(p);
  deap_params_free(NULL);
  const int sim = simulate_ok();
  if (!ok || !sim || strcmp(deap_version(), DEAP_VERSION_STRING) != 0) {
    fprintf(stderr, "hello.c: library %s, header %s, empty parameter set ok %d, simulation ok %d\n",
            deap_version(), DEAP_VERSION_STRING, ok, sim);
    return 1;
  }
  printf("%s\n", deap_version());
  return 0;
}
