/* deapfit command line: argv parsing and dispatch only; the work is in the library. */
#include "cli.h"
#include "cli_simulate.h"

#include <string.h>

static void usage(FILE *out) {
  fprintf(out,
          "deapfit %s: material parameters of dielectric elastomer films from tensile and\n"
          "relaxation tests, and the energy a generator made of them harvests.\n"
          "\n"
          "Usage:\n"
          "  deapfit TENSILE.csv [RELAX.csv] [options]   fit, write parameters, simulate the default scene\n"
          "  deapfit fit --tensile F... [--relax F...] -o OUT.json [options]\n"
          "  deapfit fit --batch DIR|LIST -o OUTDIR [options]   fit each CSV alone, with a summary\n"
          "  deapfit synth PARAMS.json -o OUT.csv [--protocol tensile|relaxation|cyclic] ...\n"
          "  deapfit predict PARAMS.json --tensile F... [-o OUT.csv]   model vs measured curves\n"
          "  deapfit simulate PARAMS.json [SCENE.json] [--json] [--trajectory OUT.csv]\n"
          "  deapfit measure TRACE.csv [--shunt OHM] [--json] [--compare PARAMS.json SCENE.json]\n"
          "  deapfit sweep PARAMS.json --kind prestretch|area|frequency [-o OUT.csv]\n"
          "  deapfit help COMMAND | --version\n"
          "\n"
          "Units: stress in Pa, time in s, relaxation times tau in s, Yeoh constants C10, C20, C30\n"
          "in Pa (instantaneous), capacitance in F, energy in J, power in W.\n"
          "Run 'deapfit help fit' for the fit options, 'deapfit help batch' for batches.\n"
          "\n"
          "Outputs: written to a temporary '.NAME.deapfit-tmp.PID' beside NAME and renamed into\n"
          "place; an existing file is replaced only with --force; devices, FIFOs and directories\n"
          "are never replaced ('-' = standard output). An interrupted run (SIGINT, SIGTERM, SIGHUP,\n"
          "...) removes its temporary; only SIGKILL can leave one, under that name.\n",
          deap_version());
}

static int dispatch(int argc, char **argv) {
  const char *cmd = argv[1];
  if (!strcmp(cmd, "--help") || !strcmp(cmd, "-h")) {
    usage(stdout);
    return CLI_OK;
  }
  if (!strcmp(cmd, "--version")) {
    printf("deapfit %s\n", deap_version());
    return CLI_OK;
  }
  if (!strcmp(cmd, "help")) {
    if (argc > 2 && !strcmp(argv[2], "fit")) {
      char *h[] = {argv[0], "--help", NULL};
      return cli_fit_main(2, h, 0);
    }
    if (argc > 2 && !strcmp(argv[2], "batch")) {
      char *h[] = {argv[2], "--help", NULL};
      return cli_batch_main(2, h);
    }
    if (argc > 2 && !strcmp(argv[2], "measure")) {
      char *h[] = {argv[2], "--help", NULL};
      return cli_measure_main(2, h);
    }
    if (argc > 2 && !strcmp(argv[2], "synth")) {
      char *h[] = {argv[0], "--help", NULL};
      return cli_synth_main(2, h);
    }
    usage(stdout);
    return CLI_OK;
  }
  int rc = cli_check_outputs(argc, argv);
  if (rc) return rc;
  if (!strcmp(cmd, "fit") && cli_is_batch(argc - 1, argv + 1)) return cli_batch_main(argc - 1, argv + 1);
  if (!strcmp(cmd, "fit")) return cli_fit_main(argc - 1, argv + 1, 0);
  if (!strcmp(cmd, "synth")) return cli_synth_main(argc - 1, argv + 1);
  if (!strcmp(cmd, "predict")) return cli_predict_main(argc - 1, argv + 1);
  if (!strcmp(cmd, "measure")) return cli_measure_main(argc - 1, argv + 1);
  if (!strcmp(cmd, "simulate")) return deap_cli_simulate(argc - 1, argv + 1);
  if (!strcmp(cmd, "sweep")) return deap_cli_sweep(argc - 1, argv + 1);
  return cli_fit_main(argc, argv, 1);
}

int main(int argc, char **argv) {
  if (argc < 2) {
    usage(stderr);
    return CLI_EUSAGE;
  }
  cli_install_signal_cleanup();
  int rc = dispatch(argc, argv);
  /* a report or JSON that did not reach its destination (full disk, closed pipe) is a failure */
  if (fflush(stdout) != 0 || ferror(stdout)) {
    fprintf(stderr, "deapfit: error writing to standard output\n");
    if (rc == CLI_OK) rc = CLI_EOUTPUT;
  }
  return rc;
}
