#include "deapfit/deapfit.h"
#include <stdio.h>
int main(void) { printf("deapfit %s\n", deap_version()); return 0; }
