#include "deapfit/version.h"

const char *deap_version(void) { return DEAP_VERSION_STRING; }
