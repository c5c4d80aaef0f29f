# Helpers that give every meshloc target the same flags.

# Warnings (as errors unless MESHLOC_WERROR is off) for meshloc's own code only:
# third-party headers come in as SYSTEM includes and are not checked.
function(meshloc_set_warnings target)
  target_compile_options(${target} PRIVATE -Wall -Wextra -Wpedantic -Wno-missing-field-initializers)
  # GCC 12 reports false -Wrestrict positives inside libstdc++'s std::string
  # operator+ at -O3 (GCC bug 105329); they are not in our code.
  if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
    target_compile_options(${target} PRIVATE -Wno-restrict)
  endif()
  if(MESHLOC_WERROR)
    target_compile_options(${target} PRIVATE -Werror)
  endif()
endfunction()

# meshloc_add_tool(ml-foo SOURCES main.cc LIBS meshloc::render)
function(meshloc_add_tool name)
  cmake_parse_arguments(ARG "" "" "SOURCES;LIBS" ${ARGN})
  add_executable(${name} ${ARG_SOURCES})
  target_link_libraries(${name} PRIVATE ${ARG_LIBS})
  meshloc_set_warnings(${name})
  set_target_properties(${name} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)
  install(TARGETS ${name} RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
endfunction()
