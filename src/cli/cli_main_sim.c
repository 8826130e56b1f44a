/* The main job's last step: the generator scene on the fitted parameters. */
#include "cli.h"
#include "cli_simulate.h"

#include <math.h>
#include <stdlib.h>

int cli_main_simulate(const deap_params *p, const char *scene_path, int json) {
  if (!isfinite(p->material.C10)) {
    fprintf(stderr, "deapfit: no Yeoh constants were fitted (no file had a stretch column), so no "
                    "generator scene can be simulated\n");
    return CLI_ESIM;
  }
  deap_scene scene;
  deap_error err;
  deap_error_clear(&err);
  if (scene_path) {
    deap_scene_options so = deap_scene_default_options();
    if (deap_scene_read(scene_path, &so, &scene, &err)) {
      cli_print_error(&err);
      return CLI_EINPUT;
    }
  } else {
    deap_scene_default(&scene);
  }
  deap_sim_result *r = malloc(sizeof *r);
  if (!r) return CLI_ESIM;
  int rc = deap_simulate(&p->material, &scene, NULL, r, &err);
  if (rc && rc != DEAP_EUNSTABLE) {
    cli_print_error(&err);
    free(r);
    return CLI_ESIM;
  }
  if (json) {
    char *pt = deap_params_to_json(p), *st = deap_sim_result_to_json(&scene, r);
    if (!pt || !st) {
      free(pt);
      free(st);
      free(r);
      return CLI_ESIM;
    }
    printf("{\n\"parameters\": %s,\n\"simulation\": %s}\n", pt, st);
    free(pt);
    free(st);
  } else {
    printf("\nGenerator scene: %s\n", scene_path ? scene_path : "built-in default (the paper's design scene, "
                                                   "datasets/scenes/paper-design-lp3.json)");
    deap_cli_print_sim_report(stdout, &scene, r);
    if (!scene_path)
      printf("  note: the default scene is the paper's design point held inside every limit:\n"
             "  stretched to 0.95 of the rupture stretch and poled at 0.95 of the 140 MV/m cap at\n"
             "  lmax, 10 Hz (docs/simulator.md). Give --scene FILE for your own generator.\n");
    if (rc == DEAP_EUNSTABLE) {
      char buf[1024];
      printf("  (the cycle stopped: %s)\n", deap_error_format(&err, buf, sizeof buf));
    }
  }
  free(r);
  return CLI_OK;
}
