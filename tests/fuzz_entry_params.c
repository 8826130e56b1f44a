/* tools/fuzz_params.c's libFuzzer entry point, renamed deap_fuzz_entry_params, for test_fuzz_replay. */
#define DEAP_LIBFUZZER
#define LLVMFuzzerTestOneInput deap_fuzz_entry_params
#include "fuzz_params.c"
