/* The main job's last step: the generator scene on the fitted parameters. */
#include "cli.h"
#include "cli_simulate.h"
#include "cli_check.h"
#include "cli_uq.h"
#include "cli_plot.h"
#include "uq_result_internal.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

int cli_main_simulate(const deap_params *p, const deap_param_dist *bootstrap,
                      const char *scene_path, int json, cli_plot_uq *keep) {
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
  cli_batch_inputs in = {.n = 0}; /* the nearest-set search skips a set fitted to these files */
  for (size_t f = 0; f < p->n_inputs && in.n < 32; f++)
    if (p->inputs[f].sha256[0]) memcpy(in.sha256[in.n++], p->inputs[f].sha256, 65);
  int rc = deap_simulate(&p->material, &scene, NULL, r, &err);
  if (rc && rc != DEAP_EUNSTABLE) {
    cli_print_error(&err);
    free(r);
    return CLI_ESIM;
  }
  deap_param_dist *dist = malloc(sizeof *dist);
  deap_uq_result *ur = malloc(sizeof *ur);
  if (dist && bootstrap) *dist = *bootstrap;
  deap_uq_options uo = deap_uq_default_options();
  int urc = dist && ur && !cli_plot_uq_prepare(keep, &uo)
                ? cli_uq_run(bootstrap ? NULL : p, &scene, &uo, dist, ur)
                : CLI_ESIM;
  if (json) {
    char *pt = deap_params_to_json(p), *st = deap_sim_result_to_json(&scene, r);
    char *ut = urc == CLI_OK ? deap_uq_result_to_json(dist, ur) : NULL, *ct = NULL;
    if (urc == CLI_OK) cli_check_nearest(dist, &in, &scene, NULL, &ct);
    if (!pt || !st) {
      free(pt);
      free(st);
      free(ut);
      free(r);
      free(dist);
      free(ur);
      return CLI_ESIM;
    }
    printf("{\n\"parameters\": %s,\n\"simulation\": %s,\n\"uncertainty\": %s,\n\"check\": %s}\n", pt,
           st, ut ? ut : "null", ct ? ct : "null");
    free(ct);
    free(pt);
    free(st);
    free(ut);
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
    if (urc == CLI_OK) cli_uq_print(stdout, dist, ur);
    if (urc == CLI_OK) cli_check_nearest(dist, &in, &scene, stdout, NULL);
  }
  free(r);
  free(dist);
  if (keep && urc == CLI_OK) keep->res = ur; /* handed over with the samples */
  else free(ur);
  return urc;
}

int cli_main_scene_checked(const char *path) {
  deap_scene_options so = deap_scene_default_options();
  deap_scene scene;
  deap_error err;
  deap_error_clear(&err);
  if (!deap_scene_read(path, &so, &scene, &err)) return CLI_OK;
  cli_print_error(&err);
  return CLI_EINPUT;
}
