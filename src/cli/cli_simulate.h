/* The simulator's subcommands: `deapfit simulate` and `deapfit sweep`, and the report the main job
 * prints at its end. CLI only (prints). */
#ifndef DEAP_CLI_SIMULATE_H
#define DEAP_CLI_SIMULATE_H

#include "deapfit/sim.h"
#include <stdio.h>

/* `simulate PARAMS.json [SCENE.json] [--json] [--trajectory OUT.csv] [--full]
 *  [--integrator explicit|implicit|NAME] [--dynamics auto|quasi-static|dynamic] [--rtol X]
 *  [--cycles N] [--force]`; argv[0] is the subcommand name. Returns a CLI exit code. */
int deap_cli_simulate(int argc, char **argv);

/* `sweep PARAMS.json --kind prestretch|area|frequency [--scene S] [-o OUT.csv|.json] [--full]
 *  [--force]`; without -o the table goes to stdout as CSV. Returns a CLI exit code. */
int deap_cli_sweep(int argc, char **argv);

/* Human-readable report of one simulated cycle, with units: cycle energies, limits and margins,
 * what the fidelity analysis dropped and the error bound. */
/* The material of a parameter file / a scene file (NULL = the default scene); print the error
 * and return CLI_EINPUT on failure. */
int deap_cli_load_material(const char *path, deap_material *mat);
int deap_cli_load_scene(const char *path, deap_scene *s);

void deap_cli_print_sim_report(FILE *out, const deap_scene *scene, const deap_sim_result *r);

#endif
