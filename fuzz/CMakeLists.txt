# libFuzzer targets (EPC_BUILD_FUZZ=ON, clang): fuzz/<name>_fuzzer.cpp -> bin/fuzz_<name>, with its
# seed corpus in fuzz/corpus/<name>/. `make fuzz` runs each of them (see README.md, "Checks").
file(GLOB EPC_FUZZ_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_fuzzer.cpp)
foreach(source ${EPC_FUZZ_SOURCES})
  get_filename_component(name ${source} NAME_WE)
  string(REGEX REPLACE "_fuzzer$" "" name ${name})
  add_executable(fuzz_${name} ${source})
  target_include_directories(fuzz_${name} PRIVATE ${PROJECT_SOURCE_DIR}/src)
  target_link_libraries(fuzz_${name} PRIVATE epc nlohmann_json::nlohmann_json yaml-cpp)
  target_compile_options(fuzz_${name} PRIVATE -fsanitize=fuzzer-no-link)
  target_link_options(fuzz_${name} PRIVATE -fsanitize=fuzzer)
  epc_set_warnings(fuzz_${name})
endforeach()

# Writes the seed corpora of the file-format targets (see seed_writer.cpp).
add_executable(epc_fuzz_seeds seed_writer.cpp)
target_include_directories(epc_fuzz_seeds PRIVATE ${PROJECT_SOURCE_DIR}/src)
target_link_libraries(epc_fuzz_seeds PRIVATE epc nlohmann_json::nlohmann_json)
epc_set_warnings(epc_fuzz_seeds)
