/* The command table of the deapfit command line: dispatch, `deapfit help [COMMAND]`, --version.
 * The man page (tools/gen_man.sh) is generated from the same help texts. */
#ifndef DEAP_CLI_HELP_H
#define DEAP_CLI_HELP_H

#include <stdio.h>

/* One subcommand: its name, a one-line summary with its synopsis, and its entry point
 * (argv[0] is the subcommand's name; "--help" as argv[1] prints its help and returns 0). */
typedef struct cli_command {
  const char *name;
  const char *synopsis;
  int (*run)(int argc, char **argv);
  const struct cli_opt_table *table; /* its options (cli_opt.h): the help comes from it */
} cli_command;

/* The subcommand called name, or NULL. */
const cli_command *cli_command_find(const char *name);

/* The general help: what deapfit is for, every command's synopsis, units, where to go next. */
void cli_usage(FILE *out);

/* `deapfit help [COMMAND]` (argv[0] = "help"): the general help, a command's help, or exit code
 * 2 with a message for an unknown command. `deapfit help --list` prints the command names, one
 * per line (for tools/gen_man.sh); `deapfit help --options COMMAND` the command's options, one
 * per line (cli_opt_list: for the tests that drive every option from the table). */
int cli_help_main(int argc, char **argv);

#endif
