/* The option groups that several commands share (cli_opt.h): one entry per option, so that
 * --mode, --gauge-length, ... mean one thing, take one kind of value and are explained once. */
#include "cli_opt.h"
#include "deapfit/deapfit.h"

/* The library's own parsers decide which words a CHOICE takes (cli_opt.accept). */
int cli_accept_mode(const char *v) {
  deap_mode m;
  return deap_mode_parse(v, &m);
}
int cli_accept_slack(const char *v) {
  deap_slack s;
  return deap_slack_parse(v, &s);
}
int cli_accept_formulation(const char *v) {
  deap_formulation f;
  return deap_formulation_parse(v, &f);
}

const cli_opt cli_opts_help[] = {
    {.type = CLI_OPT_FLAG, .id = CLI_ID_HELP, .name = "--help", .alias = "-h",
     .flags = CLI_OPT_HELP | CLI_OPT_NOREC},
    {.type = CLI_OPT_END},
};

const cli_opt cli_opts_input_files[] = {
    {.type = CLI_OPT_INPUT, .id = CLI_ID_TENSILE, .name = "--tensile", .arg = "FILE",
     .help = "a tensile test (repeatable)"},
    {.type = CLI_OPT_INPUT, .id = CLI_ID_RELAX, .name = "--relax", .arg = "FILE",
     .help = "a stress-relaxation test (repeatable)"},
    {.type = CLI_OPT_CHOICE, .id = CLI_ID_MODE, .name = "--mode", .arg = "M",
     .choices = "uniaxial|equibiaxial|pure-shear", .accept = cli_accept_mode, .def = "uniaxial",
     .help = "uniaxial | equibiaxial | pure-shear for the files given after it\n"
             "(in every command); default uniaxial, also for files before it"},
    {.type = CLI_OPT_END},
};

const cli_opt cli_opts_reading[] = {
    {.type = CLI_OPT_POSITIVE, .id = CLI_ID_GAUGE_LENGTH, .name = "--gauge-length", .arg = "MM",
     .unit = "mm", .help = "gauge length in mm: displacement -> stretch = 1 + d/L0"},
    {.type = CLI_OPT_POSITIVE, .id = CLI_ID_AREA, .name = "--area", .arg = "MM2", .unit = "mm^2",
     .help = "cross-section in mm^2: force -> nominal stress = F/A0"},
    {.type = CLI_OPT_STRING, .id = CLI_ID_COLUMNS, .name = "--columns", .arg = "SPEC",
     .help = "override column roles, e.g. 'time[s],displacement[mm],force[N]'"},
    {.type = CLI_OPT_POSITIVE, .id = CLI_ID_STRETCH_RATE, .name = "--stretch-rate", .arg = "R",
     .unit = "1/s",
     .help = "1/s: a file without a time column is a constant-rate test at R\n"
             "(loading and unloading; e.g. a curve digitised from a paper);\n"
             "files with a time column keep their own"},
    {.type = CLI_OPT_END},
};
