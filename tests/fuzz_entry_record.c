/* tools/fuzz_record.c's libFuzzer entry point, renamed deap_fuzz_entry_record, for test_fuzz_replay. */
#define DEAP_LIBFUZZER
#define LLVMFuzzerTestOneInput deap_fuzz_entry_record
#include "fuzz_record.c"
