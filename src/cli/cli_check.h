/* `deapfit check`: a batch against a reference VHB 4910 set (datasets/literature or a file). */
#ifndef DEAP_CLI_CHECK_H
#define DEAP_CLI_CHECK_H

#include "deapfit/check.h"
#include <stdio.h>

/* `check PARAMS.json | --tensile F... [--relax F...] [options]`; argv[0] is "check". Exit 0 PASS,
 * 8 WARN (CLI_WARN), 9 FAIL (CLI_FAIL); 2 usage, 3 bad input, 10 out of memory. */
int cli_check_main(int argc, char **argv);

/* The SHA-256 digests of a batch's input files, so that the literature context leaves out a
 * bundled set fitted to the same files (deapfit's own fit of the shared files is bundled). */
typedef struct cli_batch_inputs {
  size_t n;
  char sha256[32][65];
} cli_batch_inputs;

/* The main command's last step: the batch as literature context (no verdict): the model form
 * against every bundled set inside the range it is valid for, those fitted to the batch's own
 * inputs (NULL: none known) listed as not compared; printed (text) or returned as JSON in
 * *json_out (caller frees). Returns 0 or -1 (printed). */
int cli_check_nearest(const deap_param_dist *batch, const cli_batch_inputs *inputs,
                      const deap_scene *scene, FILE *out, char **json_out);

#endif
