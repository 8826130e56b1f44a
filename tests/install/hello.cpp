// Built against the installed deapfit by test_install: the C API called from C++ (it links only
// if every public header declares its functions extern "C").
#include <deapfit/deapfit.h>

#include <cstdio>
#include <memory>
#include <string>

int main() {
  std::unique_ptr<deap_params, void (*)(deap_params *)> p(deap_params_alloc(), deap_params_free);
  if (!p || deap_params_count(p.get()) != 0 || std::string(deap_strerror(DEAP_OK)).empty()) return 1;
  const std::string version = deap_version();
  if (version != DEAP_VERSION_STRING) {
    std::fprintf(stderr, "hello.cpp: library %s, header %s\n", version.c_str(), DEAP_VERSION_STRING);
    return 1;
  }
  std::printf("%s\n", version.c_str());
  return 0;
}
