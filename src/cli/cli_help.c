/* The command table, the general help and `deapfit help COMMAND`. */
#include "cli_help.h"
#include "cli.h"
#include "cli_check.h"
#include "cli_qa.h"
#include "cli_simulate.h"

#include <string.h>

/* The main job `deapfit TENSILE.csv [RELAX.csv]` has the fit's options plus its own. */
static int run_main(int argc, char **argv) { return cli_fit_main(argc, argv, 1); }

static const cli_command commands[] = {
    {"main",
     "deapfit TENSILE.csv [RELAX.csv] [-o OUT.json] [--plot DIR] [options]   fit, report, "
     "simulate the default scene",
     run_main, &cli_main_table},
    {"fit", "deapfit fit --tensile F... [--relax F...] -o OUT.json [--stretch-rate R] [--plot DIR] "
     "[options]",
     cli_fit_or_batch_main, &cli_fit_table},
    {"batch",
     "deapfit fit --batch DIR|LIST -o OUTDIR [options]   each CSV fitted alone, with a summary",
     cli_batch_main, &cli_batch_table},
    {"predict",
     "deapfit predict PARAMS.json --tensile F... [--stretch-rate R] [-o OUT.csv] [--plot DIR]   "
     "model vs measured curves",
     cli_predict_main, &cli_predict_table},
    {"simulate",
     "deapfit simulate PARAMS.json [SCENE.json] [--json] [--trajectory OUT.csv "
     "[--trajectory-rate HZ]] [--plot DIR]",
     deap_cli_simulate, &cli_simulate_table},
    {"check",
     "deapfit check PARAMS.json | --tensile F... [--relax F...] [--against NAME|FILE]   batch "
     "vs literature",
     cli_check_main, &cli_check_table},
    {"reference",
     "deapfit reference --tensile F... [--relax F...] -o REF.json [options]   a reference from "
     "an approved batch's specimens (check --against REF.json)",
     cli_reference_main, &cli_reference_table},
    {"measure",
     "deapfit measure TRACE.csv [--shunt OHM] [--json] [--plot DIR] [--compare PARAMS.json "
     "SCENE.json [--uq-samples N | --no-uncertainty]]   capacitances and energy from a bench trace",
     cli_measure_main, &cli_measure_table},
    {"dma",
     "deapfit dma FILE [--reference-temperature C] [--prony-terms N|auto] [--json] [-o OUT.json]"
     "   master curve, shift factors, WLF, Arrhenius and Prony series of a DMA sweep",
     cli_dma_main, &cli_dma_table},
    {"sweep",
     "deapfit sweep PARAMS.json --kind prestretch|area|frequency [-o OUT.csv] [--plot DIR]",
     deap_cli_sweep, &cli_sweep_table},
    {"synth", "deapfit synth PARAMS.json -o OUT.csv [--protocol tensile|relaxation|cyclic] ... | "
              "--trace IN.csv -o OUT.csv [--current-noise A] [--voltage-noise V] [--seed S]",
     cli_synth_main, &cli_synth_table},
    {"refit",
     "deapfit refit PARAMS.json (-o OUT.json | --json) [--force] [--plot DIR]   the fit "
     "again, from the arguments the file records",
     cli_refit_main, &cli_refit_table},
    {"export", "deapfit export --format abaqus|ansys PARAMS.json [-o FILE] [--units SI|mm-N-s]",
     cli_export_main, &cli_export_table},
};
#define N_COMMANDS (sizeof commands / sizeof commands[0])

const cli_command *cli_command_find(const char *name) {
  for (size_t i = 0; i < N_COMMANDS; i++)
    if (!strcmp(commands[i].name, name)) return &commands[i];
  return NULL;
}

void cli_usage(FILE *out) {
  fprintf(out,
          "deapfit %s: material parameters of dielectric elastomer films from tensile and\n"
          "relaxation tests, and the energy a generator made of them harvests.\n"
          "\n"
          "Usage:\n",
          deap_version());
  for (size_t i = 0; i < N_COMMANDS; i++) fprintf(out, "  %s\n", commands[i].synopsis);
  fprintf(
      out,
      "  deapfit help COMMAND | --version\n"
      "\n"
      "Units: stress in Pa, time in s, relaxation times tau in s, Yeoh constants C10, C20, C30\n"
      "in Pa (instantaneous), capacitance in F, energy in J, power in W.\n"
      "Outputs: written to a temporary '.NAME.deapfit-tmp.PID' beside NAME and renamed into\n"
      "place; an existing file is replaced only with --force; devices, FIFOs and directories\n"
      "are never replaced ('-' = standard output). An interrupted run (SIGINT, SIGTERM, SIGHUP,\n"
      "...) removes its temporary; only SIGKILL can leave one, under that name. Every output\n"
      "(-o, --trajectory, --plot DIR holding figures) is checked before any work.\n"
      "Progress: on stderr when it is a terminal (stage, share done, time left); --progress\n"
      "prints it as lines anywhere, --quiet silences it (any command).\n"
      "Run 'deapfit help COMMAND' for a command's options (COMMAND: %s",
      commands[0].name);
  for (size_t i = 1; i < N_COMMANDS; i++) fprintf(out, ", %s", commands[i].name);
  fprintf(out, ").\n");
}

int cli_help_main(int argc, char **argv) {
  if (argc < 2) {
    cli_usage(stdout);
    return CLI_OK;
  }
  if (!strcmp(argv[1], "--list")) {
    for (size_t i = 0; i < N_COMMANDS; i++) printf("%s\n", commands[i].name);
    return CLI_OK;
  }
  const int options = !strcmp(argv[1], "--options") && argc > 2;
  const cli_command *c = cli_command_find(argv[1 + options]);
  if (!c) {
    fprintf(stderr, "deapfit help: unknown command '%s'; the commands are: %s", argv[1 + options],
            commands[0].name);
    for (size_t i = 1; i < N_COMMANDS; i++) fprintf(stderr, ", %s", commands[i].name);
    fprintf(stderr, "\n");
    return CLI_EUSAGE;
  }
  if (options) cli_opt_list(c->table, stdout);
  else cli_opt_help(c->table, stdout);
  return CLI_OK;
}
