# Sanitizer builds (see README.md, "Checks"). Each option applies to every target of
# the build, so that the library the tests link is instrumented like them.
#   EPC_SANITIZE    AddressSanitizer + UndefinedBehaviorSanitizer; every UB report is fatal
#                   (-fno-sanitize-recover), so a test that meets UB fails (`make test-sanitize`).
#   EPC_TSAN        ThreadSanitizer (`make test-tsan`); cannot be combined with EPC_SANITIZE.

if(EPC_SANITIZE AND EPC_TSAN)
  message(FATAL_ERROR "EPC_SANITIZE and EPC_TSAN cannot be combined (ASan and TSan exclude each other)")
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
