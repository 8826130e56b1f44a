// Built against the installed deapfit by test_install: the C API called from C++ (it links only
// if every public header declares its functions extern "C"), a cycle simulated through the
// opaque result handle.
#include <deapfit/deapfit.h>

#include <cmath>
#include <cstdio>
#include <memory>
#include <string>

// The default scene on a purely hyperelastic VHB-like material: the capacitance at the peak
// stretch must be the scene's e0 er L0^2 l^4 / H0 there (to 1e-3: the moving mass overshoots).
static bool simulate_ok() {
  deap_material mat = {};
  mat.C10 = 35e3;
  mat.C20 = -250;
  mat.C30 = 6;
  deap_scene scene;
  deap_scene_default(&scene);
  deap_error err;
  deap_error_clear(&err);
  std::unique_ptr<deap_sim_result, void (*)(deap_sim_result *)> r(deap_sim_result_alloc(),
                                                                  deap_sim_result_free);
  if (!r || deap_simulate(&mat, &scene, nullptr, r.get(), &err) != DEAP_OK) return false;
  const double lmax = deap_sim_result_value(r.get(), DEAP_SIM_STRETCH_MAX);
  const double c = deap_scene_capacitance(&scene, lmax);
  return deap_sim_result_completed(r.get()) &&
         std::fabs(deap_sim_result_value(r.get(), DEAP_SIM_CAPACITANCE_MAX_F) - c) <= 1e-3 * c &&
         std::string(deap_sim_quantity_name(DEAP_SIM_POWER_W)) == "power_W";
}

int main() {
  std::unique_ptr<deap_params, void (*)(deap_params *)> p(deap_params_alloc(), deap_params_free);
  if (!p || deap_params_count(p.get()) != 0 || std::string(deap_strerror(DEAP_OK)).empty()) return 1;
  if (!simulate_ok()) {
    std::fprintf(stderr, "hello.cpp: the simulation through the public API failed\n");
    return 1;
  }
  const std::string version = deap_version();
  if (version != DEAP_VERSION_STRING) {
    std::fprintf(stderr, "hello.cpp: library %s, header %s\n", version.c_str(), DEAP_VERSION_STRING);
    return 1;
  }
  std::printf("%s\n", version.c_str());
  return 0;
}
