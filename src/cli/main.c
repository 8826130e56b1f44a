/* deapfit command line: argv parsing and dispatch only; the work is in the library. */
#include "cli.h"
#include "cli_help.h"

#include <string.h>

static int dispatch(int argc, char **argv) {
  const char *cmd = argv[1];
  if (!strcmp(cmd, "--help") || !strcmp(cmd, "-h")) {
    cli_usage(stdout);
    return CLI_OK;
  }
  if (!strcmp(cmd, "--version")) {
    printf("deapfit %s\n", deap_version());
    return CLI_OK;
  }
  if (!strcmp(cmd, "help")) return cli_help_main(argc - 1, argv + 1);
  /* each command's option table checks its output targets before any work (exit 5 at once,
   * not after a long fit) */
  const cli_command *c = strcmp(cmd, "main") ? cli_command_find(cmd) : NULL;
  if (c) return c->run(argc - 1, argv + 1);
  return cli_fit_main(argc, argv, 1);
}

int main(int argc, char **argv) {
  if (argc < 2) {
    cli_usage(stderr);
    return CLI_EUSAGE;
  }
  cli_install_signal_cleanup(); /* a signal removes the temporaries of unfinished outputs */
  cli_progress_setup(&argc, argv); /* --progress, --quiet: options of every command */
  if (argc < 2) {
    cli_usage(stderr);
    return CLI_EUSAGE;
  }
  int rc = dispatch(argc, argv);
  cli_progress_end();
  /* a report or JSON that did not reach its destination (full disk, closed pipe) is a failure */
  if (fflush(stdout) != 0 || ferror(stdout)) {
    fprintf(stderr, "deapfit: error writing to standard output\n");
    if (rc == CLI_OK) rc = CLI_EOUTPUT;
  }
  return rc;
}
