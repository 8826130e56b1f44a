/* tools/fuzz_dma.c's libFuzzer entry point, renamed deap_fuzz_entry_dma, for test_fuzz_replay. */
#define DEAP_LIBFUZZER
#define LLVMFuzzerTestOneInput deap_fuzz_entry_dma
#include "fuzz_dma.c"
