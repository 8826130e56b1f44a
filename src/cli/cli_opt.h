/* The option tables of the deapfit command line, in the manner of git's parse-options: every
 * command declares its options once (long name, alias, value type and unit, choices, default,
 * help, group), and from the table come the parsing (`--opt value`, `--opt=value`, `--` ends the
 * options), `deapfit help COMMAND` and so the man page, the output-target checks before any work,
 * the refit recorder and the batch's pass-through. Shared groups are one array each that several
 * tables include (the input files and --mode of fit, the main job, predict and check; how files
 * are read; the fit's model options, which the batch passes on), so an option name means one
 * thing in every command (tests/test_cli_opts.c checks it across all the tables).
 *
 * Adding an option: add its entry to the command's table (or to a shared group) with an id the
 * command's handler switches on; the parser checks its value's type before the handler sees it.
 * Diagnoses, the same in every command (exit code CLI_EUSAGE):
 *   deapfit CMD: unknown option '--x' (see deapfit help CMD)
 *   deapfit CMD: --x needs a value (see deapfit help CMD)
 *   deapfit CMD: --x expects WHAT, got 'VALUE'
 *   deapfit CMD: --x takes no value, got 'VALUE'
 *   deapfit CMD: --x is not an option of this form of the command (see deapfit help CMD)
 *   deapfit CMD: unexpected argument 'A' (see deapfit help CMD)
 * A table may pass on another's options (t->pass): the batch and refit hand fit's options to
 * the fits they run. */
#ifndef DEAP_CLI_OPT_H
#define DEAP_CLI_OPT_H

#include <stddef.h>
#include <stdio.h>

typedef enum cli_opt_type {
  CLI_OPT_END = 0,  /* ends a table or a group */
  CLI_OPT_GROUP,    /* the entries of a shared group (group), in place */
  CLI_OPT_TEXT,     /* help text only (a heading, a note): help printed as is */
  CLI_OPT_FLAG,     /* no value */
  CLI_OPT_STRING,   /* any text */
  CLI_OPT_INPUT,    /* an input file (refit records it as an absolute path) */
  CLI_OPT_OUTPUT,   /* an output file: checked writable before any work ('-' = standard output) */
  CLI_OPT_DIR,      /* a directory (figures, a batch's parameter files) */
  CLI_OPT_NUMBER,   /* a finite number */
  CLI_OPT_NONNEG,   /* a finite number >= 0 */
  CLI_OPT_POSITIVE, /* a finite number > 0 (in unit) */
  CLI_OPT_COUNT,    /* a whole number in [lo, hi] (hi < lo: no upper bound), or a word of choices */
  CLI_OPT_CHOICE    /* one of the words of choices */
} cli_opt_type;

/* flags of an entry */
enum {
  CLI_OPT_NOREC = 1u << 0,      /* not recorded by refit (output options, --threads) */
  CLI_OPT_FORCE = 1u << 1,      /* allows the outputs to replace existing files */
  CLI_OPT_SHOWN_ABOVE = 1u << 2, /* help: named on the line of the entry before it */
  CLI_OPT_NOT_HERE = 1u << 3,   /* help: listed, but refused (another form of the command) */
  CLI_OPT_TWO_VALUES = 1u << 4, /* takes two values: --opt V1 V2 (or --opt=V1 V2) */
  CLI_OPT_HELP = 1u << 5,       /* prints the command's help and stops */
  CLI_OPT_ANY_CASE = 1u << 6    /* CHOICE: the words match in any case (else exactly; accept may
                                 * take more spellings, as the library reads them) */
};

struct cli_opt;

typedef struct cli_opt {
  cli_opt_type type;
  int id;                      /* the command's key (its handler switches on it) */
  const char *name;            /* "--gauge-length" (or "-v" when there is no long name) */
  const char *alias;           /* another spelling ("-o", "--uq-samples"), NULL: none */
  const char *arg;             /* the value's name in help ("MM"); NULL for a flag */
  const char *unit;            /* of the value ("mm", "1/s"), in messages; NULL: none */
  const char *choices;         /* CHOICE: "uniaxial|equibiaxial|pure-shear"; COUNT: words too */
  long lo, hi;                 /* COUNT: the range (hi < lo: no upper bound) */
  const char *def;             /* the default, as text (NULL: none, or said in the help) */
  unsigned flags;              /* CLI_OPT_* above */
  const char *help;            /* help text: lines separated by '\n', after the left column */
  const char *left;            /* help's left column when it is not "ALIAS, NAME ARG" */
  const struct cli_opt *group; /* CLI_OPT_GROUP: its entries */
  int (*accept)(const char *value); /* CHOICE: 0 when the library takes a word not in choices */
  const char *example;         /* a value the command accepts (NULL: one made from the type) */
} cli_opt;

typedef struct cli_opt_table {
  const char *command;  /* in messages ("fit" -> "deapfit fit: "); NULL: "deapfit: " */
  const char *help_cmd; /* the COMMAND of 'see deapfit help COMMAND' */
  const char *usage;    /* help: the text before the options */
  const char *epilogue; /* help: the text after them (NULL: none) */
  int width;            /* help: width of the left column */
  const cli_opt *opts;  /* the entries, ending with CLI_OPT_END */
  const struct cli_opt_table *pass; /* options of another table accepted and passed on (batch) */
} cli_opt_table;

/* What the parser made of one argument. */
typedef struct cli_opt_value {
  const char *text;  /* the value as given (the argument itself for a positional one) */
  const char *text2; /* the second value of a CLI_OPT_TWO_VALUES option */
  double number;     /* NUMBER, NONNEG, POSITIVE; COUNT as a double */
  long count;        /* COUNT (-1 when a word of choices was given) */
  int choice;        /* CHOICE and a COUNT's word: index in choices, else -1 */
  int index;         /* argv index of the option (or of the positional argument) */
  int passed;        /* the entry is one of t->pass (batch: a fit option) */
} cli_opt_value;

/* Called for every option (o its entry, from t or t->pass) and every positional argument
 * (o NULL, v->text the argument), in argv order, values already checked against the entry's
 * type. Returns 0, or CLI_EUSAGE after printing why (cli_opt_bad / cli_opt_error). */
typedef int (*cli_opt_handler)(void *ctx, const cli_opt *o, const cli_opt_value *v);

/* cli_opt_parse's return after a CLI_OPT_HELP option printed the help. */
#define CLI_OPT_HELP_SHOWN (-1)

/* argv[1..argc-1] through t: each option and positional argument to h, then (when none failed)
 * every CLI_OPT_OUTPUT value checked writable (replaceable when a CLI_OPT_FORCE option was
 * given: deap_output_check) and every --plot DIR by the same rules (a directory holding
 * figures or index.html replaced only with a CLI_OPT_FORCE option). Returns 0, CLI_OPT_HELP_SHOWN (help printed on stdout), CLI_EUSAGE
 * (printed), h's code, or CLI_EOUTPUT (printed). */
int cli_opt_parse(const cli_opt_table *t, int argc, char **argv, cli_opt_handler h, void *ctx);
/* The same without the output check and, quiet, without any message (for a second pass over a
 * command line that parsed). */
int cli_opt_walk(const cli_opt_table *t, int argc, char **argv, cli_opt_handler h, void *ctx,
                 int quiet);
/* The outputs check of cli_opt_parse alone. */
int cli_opt_check_outputs(const cli_opt_table *t, int argc, char **argv);
/* Nonzero when argv (parsed through t) holds the option called name. */
int cli_opt_given(const cli_opt_table *t, int argc, char **argv, const char *name);

/* The entry of t (groups and t->pass included) spelled name ("--x" or its alias), or NULL. */
const cli_opt *cli_opt_find(const cli_opt_table *t, const char *name);
/* Visits every option entry of t (groups expanded, t->pass not); stops when fn returns nonzero. */
int cli_opt_each(const cli_opt_table *t, int (*fn)(const cli_opt *o, void *ctx), void *ctx);

/* "deapfit CMD: OPT expects WHAT, got 'VALUE'" on stderr; returns CLI_EUSAGE. */
int cli_opt_bad(const cli_opt_table *t, const cli_opt *o, const char *value, const char *what);
/* "deapfit CMD: MESSAGE" on stderr; returns CLI_EUSAGE. */
int cli_opt_error(const cli_opt_table *t, const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 2, 3)))
#endif
    ;

/* The command's help from its table: usage, every entry, epilogue. */
void cli_opt_help(const cli_opt_table *t, FILE *out);
/* One line per option of t, tab-separated: NAME ALIAS VALUES EXAMPLE BAD KIND CHOICES UNIT
 * DEFAULT (VALUES 0, 1 or 2; EXAMPLE a value the command accepts, BAD one the parser refuses;
 * KIND flag, number, choice or text; '-' where none), for `deapfit help --options COMMAND` and the tests
 * that drive every option from the table. */
void cli_opt_list(const cli_opt_table *t, FILE *out);

/* The ids of the shared groups' options (a command's own ids start at CLI_ID_LOCAL). */
enum {
  CLI_ID_HELP = 1,
  CLI_ID_TENSILE,
  CLI_ID_RELAX,
  CLI_ID_MODE,
  CLI_ID_GAUGE_LENGTH,
  CLI_ID_AREA,
  CLI_ID_COLUMNS,
  CLI_ID_STRETCH_RATE,
  CLI_ID_OUTPUT,
  CLI_ID_FORCE,
  CLI_ID_JSON,
  CLI_ID_PLOT,
  CLI_ID_VERBOSE,
  CLI_ID_SAMPLES,
  CLI_ID_SEED,
  CLI_ID_NO_UNCERTAINTY,
  CLI_ID_SLACK,
  CLI_ID_FORMULATION,
  CLI_ID_LOCAL = 100
};

/* The shared groups (cli_opt_groups.c). */
extern const cli_opt cli_opts_help[];        /* -h, --help */
extern const cli_opt cli_opts_input_files[]; /* --tensile, --relax, --mode */
extern const cli_opt cli_opts_reading[];     /* --gauge-length, --area, --columns, --stretch-rate */
/* accept hooks for the library's words (0 when deap_mode_parse / deap_slack_parse /
 * deap_formulation_parse takes v), shared by every table that offers them */
int cli_accept_mode(const char *v);
int cli_accept_slack(const char *v);
int cli_accept_formulation(const char *v);

/* Every command's table (for help, the man page and the tests). */
extern const cli_opt_table cli_main_table, cli_fit_table, cli_batch_table, cli_predict_table,
    cli_simulate_table, cli_check_table, cli_measure_table, cli_dma_table, cli_sweep_table,
    cli_synth_table, cli_refit_table, cli_export_table;

#endif
