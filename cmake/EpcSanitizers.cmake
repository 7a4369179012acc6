# Sanitizer and fuzzing builds (see README.md, "Checks"). Each option applies to every target of
# the build, so that the library the tests and fuzzers link is instrumented like them.
#   EPC_SANITIZE    AddressSanitizer + UndefinedBehaviorSanitizer; every UB report is fatal
#                   (-fno-sanitize-recover), so a test that meets UB fails (`make test-sanitize`).
#   EPC_TSAN        ThreadSanitizer (`make test-tsan`); cannot be combined with EPC_SANITIZE.
#   EPC_BUILD_FUZZ  the libFuzzer targets in fuzz/ (clang only, `make fuzz`); the whole build gets
#                   libFuzzer's coverage instrumentation, which the tests of the same build ignore.
#                   Combined with EPC_SANITIZE in `make test-sanitize`, so both share one library.

if(EPC_SANITIZE AND EPC_TSAN)
  message(FATAL_ERROR "EPC_SANITIZE and EPC_TSAN cannot be combined (ASan and TSan exclude each other)")
endif()
if(EPC_BUILD_FUZZ AND NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
  message(FATAL_ERROR "EPC_BUILD_FUZZ needs clang (libFuzzer), e.g. -DCMAKE_CXX_COMPILER=clang++-14")
endif()

if(EPC_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer
                      -fno-sanitize-recover=all)
  add_link_options(-fsanitize=address,undefined)
endif()

if(EPC_TSAN)
  add_compile_options(-fsanitize=thread -fno-omit-frame-pointer)
  add_link_options(-fsanitize=thread)
endif()

if(EPC_BUILD_FUZZ)
  # libFuzzer's edge coverage in every object (tests of the same build run about 5 % slower). Its
  # comparison tracing, which guides mutations through checks of exact values but makes numeric
  # code about 2.5x slower, is added only for the file readers (epc_fuzz_trace_comparisons, in
  # CMakeLists.txt) and the fuzz targets. Only the fuzz targets link libFuzzer itself
  # (-fsanitize=fuzzer, fuzz/CMakeLists.txt); the sanitizer runtimes define the coverage hooks
  # for the other programs.
  add_compile_options(-fsanitize-coverage=inline-8bit-counters,pc-table)
endif()

# Comparison tracing for libFuzzer on `sources` (no-op unless EPC_BUILD_FUZZ).
function(epc_fuzz_trace_comparisons)
  if(EPC_BUILD_FUZZ)
    set_property(SOURCE ${ARGN} APPEND PROPERTY COMPILE_OPTIONS -fsanitize-coverage=trace-cmp)
  endif()
endfunction()
