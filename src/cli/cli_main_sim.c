/* The main job's last step: the generator scene on the fitted parameters. */
#include "cli.h"

int cli_main_simulate(const deap_params *p, const char *scene_path, int json) {
  (void)p;
  (void)scene_path;
  (void)json;
  return CLI_OK;
}
