/* Built against the installed deapfit by test_install: prints the linked library's version. */
#include <deapfit/deapfit.h>
#include <stdio.h>
#include <string.h>

int main(void) {
  deap_params *p = deap_params_alloc();
  double cov[1];
  size_t needed = 1;
  /* an empty parameter set: no fitted parameters, no covariance */
  const int ok = p && deap_params_count(p) == 0 &&
                 deap_params_covariance(p, cov, 1, &needed) == DEAP_EDATA && needed == 0;
  deap_params_free(p);
  deap_params_free(NULL);
  if (!ok || strcmp(deap_version(), DEAP_VERSION_STRING) != 0) {
    fprintf(stderr, "hello.c: library %s, header %s, empty parameter set ok %d\n", deap_version(),
            DEAP_VERSION_STRING, ok);
    return 1;
  }
  printf("%s\n", deap_version());
  return 0;
}
