cmake_minimum_required(VERSION 3.20)
project(slipbench VERSION 0.13.0 LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()

option(SLIPBENCH_SANITIZE "Build with AddressSanitizer and UBSan" OFF)
option(SLIPBENCH_TSAN "Build with ThreadSanitizer (make test-tsan)" OFF)
option(SLIPBENCH_WERROR "Treat warnings as errors (CI builds)" OFF)
if(SLIPBENCH_SANITIZE AND SLIPBENCH_TSAN)
  message(FATAL_ERROR "SLIPBENCH_SANITIZE (ASan) and SLIPBENCH_TSAN cannot be combined")
endif()
# The Python module (`import slipbench`): not in the sanitizer builds, whose
# runtimes a plain python3 cannot load.
if(SLIPBENCH_SANITIZE OR SLIPBENCH_TSAN)
  set(SLIPBENCH_PYTHON_DEFAULT OFF)
else()
  set(SLIPBENCH_PYTHON_DEFAULT ON)
endif()
option(SLIPBENCH_PYTHON "Build the Python module into build/python" ${SLIPBENCH_PYTHON_DEFAULT})
add_compile_options(-Wall -Wextra)
if(SLIPBENCH_WERROR)
  add_compile_options(-Werror)
endif()
if(SLIPBENCH_SANITIZE OR SLIPBENCH_TSAN)
  # Line tables and function names (-g1) are all a sanitizer's stack needs;
  # full debug info made the ASan build's compile ~30 % slower (report.cpp:
  # 57 s against 40 s), in CI's budget.
  string(REPLACE "-g" "-g1" CMAKE_CXX_FLAGS_RELWITHDEBINFO "${CMAKE_CXX_FLAGS_RELWITHDEBINFO}")
endif()
if(SLIPBENCH_SANITIZE)
  # -fno-sanitize-recover: an undefined-behaviour report fails the test.
  add_compile_options(-fsanitize=address,undefined -fno-sanitize-recover=all
                      -fno-omit-frame-pointer)
  add_link_options(-fsanitize=address,undefined)
endif()
if(SLIPBENCH_TSAN)
  # The TBB pool, the journal's writer thread and the engine's queue share
  # state (make test-tsan runs the tests that drive them).
  add_compile_options(-fsanitize=thread -fno-omit-frame-pointer)
  add_link_options(-fsanitize=thread)
endif()

find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(TBB REQUIRED)
find_package(Boost 1.74 REQUIRED COMPONENTS program_options)
find_package(HDF5 REQUIRED COMPONENTS C CXX)
find_package(SUNDIALS REQUIRED)
find_package(GTest REQUIRED)
find_package(benchmark REQUIRED)
# pagmo2: only the tests' oracle for our CMA-ES (src/search/cmaes.hpp says why
# the library itself does not run the search).
find_package(Pagmo REQUIRED)

file(READ ${CMAKE_CURRENT_SOURCE_DIR}/studies/default.ini SLIPBENCH_DEFAULT_STUDY)
configure_file(src/study/default_study.cpp.in ${CMAKE_CURRENT_BINARY_DIR}/default_study.cpp @ONLY)
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS studies/default.ini)

add_library(slipbench_core
  ${CMAKE_CURRENT_BINARY_DIR}/default_study.cpp
  src/model/plant.cpp
  src/model/contact_law.cpp
  src/model/path.cpp
  src/model/controller.cpp
  src/model/laws/registry.cpp
  src/model/laws/pena2014.cpp
  src/model/laws/samson.cpp
  src/model/laws/kanayama.cpp
  src/study/scenario.cpp
  src/study/study_file.cpp
  src/study/sampling.cpp
  src/study/make_study.cpp
  src/sim/closed_loop.cpp
  src/sim/stepper.cpp
  src/sim/rigid_hold.cpp
  src/sim/ida_stepper.cpp
  src/sim/simulation.cpp
  src/sim/sampled.cpp
  src/sim/record.cpp
  src/io/trajectory_file.cpp
  src/io/row_schema.cpp
  src/io/run_ranking.cpp
  src/io/results_file.cpp
  src/io/journal.cpp
  src/util/file_safety.cpp
  src/util/error.cpp
  src/report/report.cpp
  src/report/strata.cpp
  src/report/aggregate.cpp
  src/report/text_layout.cpp
  src/report/json.cpp
  src/report/compare.cpp
  src/stats/paired_stats.cpp
  src/stats/statistics.cpp
  src/run/sample.cpp
  src/run/drive.cpp
  src/run/front_end.cpp
  src/run/replay.cpp
  src/run/boundary.cpp
  src/run/engine.cpp
  src/run/engine_evaluate.cpp
  src/run/worker.cpp
  src/run/falsify.cpp
  src/run/estimate.cpp
  src/run/summary_text.cpp
  src/run/stored_runs.cpp
  src/search/cmaes.cpp
  src/search/subset.cpp
)
# The API is include/slipbench (what a library or Python user needs); the
# internal headers (src/<layer>/*.hpp, included as "io/journal.hpp") are the
# library's own. The CLI, the Python module and the tests, which use some
# internals, add src/ as a PRIVATE include directory of their own.
target_include_directories(slipbench_core PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_include_directories(slipbench_core PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
set(SLIPBENCH_INTERNAL_INCLUDE ${CMAKE_CURRENT_SOURCE_DIR}/src)
target_link_libraries(slipbench_core PUBLIC Eigen3::Eigen Boost::boost
  TBB::tbb ${HDF5_CXX_LIBRARIES} ${HDF5_LIBRARIES}
  SUNDIALS::ida_shared SUNDIALS::nvecserial_shared SUNDIALS::sunmatrixdense_shared
  SUNDIALS::sunlinsoldense_shared)
target_include_directories(slipbench_core PUBLIC ${HDF5_INCLUDE_DIRS})
target_compile_definitions(slipbench_core PUBLIC SLIPBENCH_VERSION="${PROJECT_VERSION}")
# Linked into the Python extension module as well as the executables.
set_target_properties(slipbench_core PROPERTIES POSITION_INDEPENDENT_CODE ON)

# Public headers never include internal ones (issue 15). Checked as part of
# every build, in two ways that cost about 2 s of compile together:
#  * one translation unit includes every public header with only include/
#    and Eigen (their one dependency) on the include path, so an internal
#    header (or HDF5's, Boost's, TBB's) included by a public one is an error;
#  * cmake/check_public_headers.cmake refuses a quoted include that does not
#    name "slipbench/...", which catches a relative path such as
#    "../../../src/io/journal.hpp" that the compiler would resolve.
# (One translation unit per header would also prove each self-contained, but
# costs ~45 s of CPU: most headers pull in Eigen.)
file(GLOB_RECURSE SLIPBENCH_PUBLIC_HEADERS CONFIGURE_DEPENDS
  RELATIVE ${CMAKE_CURRENT_SOURCE_DIR}/include ${CMAKE_CURRENT_SOURCE_DIR}/include/slipbench/*.hpp)
list(SORT SLIPBENCH_PUBLIC_HEADERS)
set(SLIPBENCH_PUBLIC_TU "// Generated by CMakeLists.txt: every public header, alone on include/.\n")
foreach(h ${SLIPBENCH_PUBLIC_HEADERS})
  string(APPEND SLIPBENCH_PUBLIC_TU "#include \"${h}\"\n")
endforeach()
file(CONFIGURE OUTPUT ${CMAKE_CURRENT_BINARY_DIR}/public_headers.cpp CONTENT "${SLIPBENCH_PUBLIC_TU}")
add_library(slipbench_public_headers OBJECT ${CMAKE_CURRENT_BINARY_DIR}/public_headers.cpp)
target_include_directories(slipbench_public_headers PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(slipbench_public_headers PRIVATE Eigen3::Eigen)
list(TRANSFORM SLIPBENCH_PUBLIC_HEADERS PREPEND ${CMAKE_CURRENT_SOURCE_DIR}/include/
  OUTPUT_VARIABLE SLIPBENCH_PUBLIC_HEADER_PATHS)
add_custom_command(OUTPUT ${CMAKE_CURRENT_BINARY_DIR}/public_headers.checked
  COMMAND ${CMAKE_COMMAND} -DROOT=${CMAKE_CURRENT_SOURCE_DIR}/include
          -DSTAMP=${CMAKE_CURRENT_BINARY_DIR}/public_headers.checked
          -P ${CMAKE_CURRENT_SOURCE_DIR}/cmake/check_public_headers.cmake
  DEPENDS ${SLIPBENCH_PUBLIC_HEADER_PATHS} ${CMAKE_CURRENT_SOURCE_DIR}/cmake/check_public_headers.cmake
  COMMENT "Checking that public headers include only public headers")
add_custom_target(slipbench_public_header_includes ALL
  DEPENDS ${CMAKE_CURRENT_BINARY_DIR}/public_headers.checked)

if(SLIPBENCH_PYTHON)
  # Debian's interpreter, which has numpy, pandas, h5py and matplotlib from
  # Debian packages (scripts/deps.sh), whatever python3 comes first in PATH.
  set(PYTHON_EXECUTABLE /usr/bin/python3 CACHE FILEPATH "The Python the module is built for")
  find_package(pybind11 2.6 CONFIG REQUIRED)
  set(SLIPBENCH_PYTHON_DIR ${CMAKE_BINARY_DIR}/python)
  pybind11_add_module(slipbench_python MODULE NO_EXTRAS src/python/module.cpp)
  target_link_libraries(slipbench_python PRIVATE slipbench_core)
  # run/summary_text.hpp: the text the CLI prints too.
  target_include_directories(slipbench_python PRIVATE ${SLIPBENCH_INTERNAL_INCLUDE})
  set_target_properties(slipbench_python PROPERTIES OUTPUT_NAME _core
    LIBRARY_OUTPUT_DIRECTORY ${SLIPBENCH_PYTHON_DIR}/slipbench)
  # The pure-Python part of the package, copied beside the module (edits
  # are picked up by the next build).
  file(GLOB SLIPBENCH_PY_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/python/slipbench/*.py)
  foreach(f ${SLIPBENCH_PY_SOURCES})
    get_filename_component(n ${f} NAME)
    configure_file(${f} ${SLIPBENCH_PYTHON_DIR}/slipbench/${n} COPYONLY)
  endforeach()
endif()

enable_testing()
set(SLIPBENCH_TEST_DATA ${CMAKE_CURRENT_SOURCE_DIR}/tests/data)
# The tests' scratch directory (testing::TempDir()): one per build tree, so
# that two checkouts testing at once never write the same file (they
# collided in /tmp: a bit-flip trial read the other run's file). Short,
# because some tests print it in lines they bound at 100 columns; made at
# every build, since /tmp may be emptied between builds.
string(MD5 SLIPBENCH_BUILD_HASH ${CMAKE_BINARY_DIR})
string(SUBSTRING ${SLIPBENCH_BUILD_HASH} 0 4 SLIPBENCH_BUILD_HASH)
set(SLIPBENCH_TEST_TMPDIR /tmp/s${SLIPBENCH_BUILD_HASH})
file(MAKE_DIRECTORY ${SLIPBENCH_TEST_TMPDIR})
add_custom_target(test_tmpdir ALL COMMAND ${CMAKE_COMMAND} -E make_directory ${SLIPBENCH_TEST_TMPDIR})
function(slipbench_test name)
  add_executable(${name} ${ARGN})
  # A build of only some tests (make test-tsan) makes the scratch directory too.
  add_dependencies(${name} test_tmpdir)
  target_link_libraries(${name} PRIVATE slipbench_core GTest::gtest GTest::gtest_main)
  # Tests may test internals (src/<layer>/*.hpp).
  target_include_directories(${name} PRIVATE ${SLIPBENCH_INTERNAL_INCLUDE})
  target_compile_definitions(${name} PRIVATE SLIPBENCH_TEST_DATA="${SLIPBENCH_TEST_DATA}"
    SLIPBENCH_BINARY="$<TARGET_FILE_DIR:${name}>/slipbench")
  add_test(NAME ${name} COMMAND ${name})
  # Tiers: `unit` (make test-fast, seconds each) unless relabelled `slow`.
  set_tests_properties(${name} PROPERTIES LABELS unit ENVIRONMENT
    TEST_TMPDIR=${SLIPBENCH_TEST_TMPDIR})
endfunction()

slipbench_test(plant_test tests/model/plant_test.cpp)
slipbench_test(path_test tests/model/path_test.cpp)
slipbench_test(controller_test tests/model/controller_test.cpp)
slipbench_test(law_test tests/model/law_test.cpp)
slipbench_test(dual_test tests/model/dual_test.cpp)
slipbench_test(rosenbrock_test tests/sim/rosenbrock_test.cpp)
slipbench_test(ida_test tests/sim/ida_test.cpp)

add_executable(slipbench src/cli/main.cpp)
# Boost.Program_options parses the command line (study files have their own
# parser, src/study/study_file.cpp).
target_link_libraries(slipbench PRIVATE slipbench_core Boost::program_options)
# io/file_safety.hpp, io/results_file_internal.hpp, run/summary_text.hpp.
target_include_directories(slipbench PRIVATE ${SLIPBENCH_INTERNAL_INCLUDE})
if(SLIPBENCH_PYTHON)
  # `slipbench plot` runs python3 -m slipbench.plot with the built package.
  target_compile_definitions(slipbench PRIVATE SLIPBENCH_PYTHON_DIR="${SLIPBENCH_PYTHON_DIR}"
    SLIPBENCH_PYTHON_EXECUTABLE="${PYTHON_EXECUTABLE}")
endif()
slipbench_test(simulation_test tests/sim/simulation_test.cpp)
slipbench_test(theory_test tests/sim/theory_test.cpp)
slipbench_test(cli_test tests/cli/cli_test.cpp)
add_dependencies(cli_test slipbench)
slipbench_test(lemma1_test tests/sim/lemma1_test.cpp)
slipbench_test(alloc_test tests/sim/alloc_test.cpp)
slipbench_test(jacobian_test tests/sim/jacobian_test.cpp)
slipbench_test(realism_test tests/sim/realism_test.cpp)
slipbench_test(rigid_hold_test tests/sim/rigid_hold_test.cpp)
slipbench_test(sampling_test tests/study/sampling_test.cpp)
slipbench_test(scenario_map_test tests/io/scenario_map_test.cpp)
slipbench_test(runner_test tests/run/runner_test.cpp)
# The engine's task runner, an internal header (src/run/tasks.hpp).
slipbench_test(tasks_test tests/run/tasks_test.cpp)
add_dependencies(runner_test slipbench)
slipbench_test(report_test tests/report/report_test.cpp)
slipbench_test(paired_stats_test tests/stats/paired_stats_test.cpp)

# Other libraries' integrators as Steppers (benchmarks/peers/peers.hpp): the
# work-precision benchmark's peers, linked only into it and its test, so
# CVODE and ARKODE are no dependency of the library.
# odeint's rosenbrock4 in a C++17 unit of its own: Boost 1.74's uBLAS (its
# state type) calls std::allocator::construct, which C++20 removed
# (benchmarks/peers/odeint_rodas4.hpp).
add_library(slipbench_peers_odeint OBJECT benchmarks/peers/odeint_rodas4.cpp)
set_target_properties(slipbench_peers_odeint PROPERTIES CXX_STANDARD 17
  POSITION_INDEPENDENT_CODE ON)
target_include_directories(slipbench_peers_odeint PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/benchmarks)
target_link_libraries(slipbench_peers_odeint PRIVATE Boost::boost)
add_library(slipbench_peers STATIC
  benchmarks/peers/ode_form.cpp
  benchmarks/peers/cvode_stepper.cpp
  benchmarks/peers/arkode_stepper.cpp
  benchmarks/peers/odeint_stepper.cpp
  $<TARGET_OBJECTS:slipbench_peers_odeint>)
target_include_directories(slipbench_peers PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/benchmarks)
target_link_libraries(slipbench_peers PUBLIC slipbench_core
  PRIVATE SUNDIALS::cvode_shared SUNDIALS::arkode_shared)
slipbench_test(peers_test tests/benchmarks/peers_test.cpp)
target_link_libraries(peers_test PRIVATE slipbench_peers)

# Not in the sanitizer build: timings under ASan mean nothing, and the
# benchmarks' code paths are the tests' (saves a minute of CI).
if(NOT SLIPBENCH_SANITIZE AND NOT SLIPBENCH_TSAN)
  add_executable(slipbench_bench benchmarks/bench.cpp)
  target_link_libraries(slipbench_bench PRIVATE slipbench_core benchmark::benchmark)
  # `make bench-wp` (benchmarks/README.md "Work-precision").
  add_executable(slipbench_wp benchmarks/wp.cpp)
  target_link_libraries(slipbench_wp PRIVATE slipbench_peers benchmark::benchmark)
endif()

# The studies' quick form: the scripts run and produce their outputs.
add_test(NAME studies_quick
  COMMAND sh -c "scripts/make_studies.sh --quick --out '${CMAKE_BINARY_DIR}/studies_quick' && test -s '${CMAKE_BINARY_DIR}/studies_quick/RESULTS.md' && test -s '${CMAKE_BINARY_DIR}/studies_quick/figures/paper_fig4.png' && test -s '${CMAKE_BINARY_DIR}/studies_quick/figures/paper_fig5.png' && test -s '${CMAKE_BINARY_DIR}/studies_quick/figures/paper_fillet.png' && test -s '${CMAKE_BINARY_DIR}/studies_quick/figures/tikhonov.png' && test -s '${CMAKE_BINARY_DIR}/studies_quick/figures/eps_scan.png' && test -s '${CMAKE_BINARY_DIR}/studies_quick/figures/robustness_map.png' && test -s '${CMAKE_BINARY_DIR}/studies_quick/figures/robustness_hist.png' && test -s '${CMAKE_BINARY_DIR}/studies_quick/figures/velocity_feedback.png' && test -s '${CMAKE_BINARY_DIR}/studies_quick/figures/adaptive_search.png' && test -s '${CMAKE_BINARY_DIR}/studies_quick/figures/laws_scatter.png' && test -s '${CMAKE_BINARY_DIR}/studies_quick/figures/laws_heatmap.png' && grep -q 'robustness terms buy' '${CMAKE_BINARY_DIR}/studies_quick/RESULTS.md' && grep -q 'ARCH\\|Filleted rhombi' '${CMAKE_BINARY_DIR}/studies_quick/RESULTS.md' && grep -q 'slope' '${CMAKE_BINARY_DIR}/studies_quick/RESULTS.md' && grep -q 'Table 1' '${CMAKE_BINARY_DIR}/studies_quick/RESULTS.md'"
  WORKING_DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR})
set_tests_properties(studies_quick PROPERTIES ENVIRONMENT "SLIPBENCH=$<TARGET_FILE:slipbench>"
  LABELS "slow;studies")
slipbench_test(boundary_test tests/run/boundary_test.cpp)
slipbench_test(fuzz_test tests/study/fuzz_test.cpp)
slipbench_test(hardening_test tests/run/hardening_test.cpp)
add_dependencies(hardening_test slipbench)
# Every command of the READMEs (not under the sanitizers: it re-runs the
# default study, and the commands are covered there by the other tests).
add_test(NAME readme
  COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/tests/readme_test.py
          ${CMAKE_CURRENT_SOURCE_DIR} ${CMAKE_BINARY_DIR})
set_tests_properties(readme PROPERTIES LABELS "slow;readme")
slipbench_test(fault_test tests/sim/fault_test.cpp)
slipbench_test(hardening2_test tests/run/hardening2_test.cpp)
slipbench_test(strategy_test tests/run/strategy_test.cpp)
target_link_libraries(strategy_test PRIVATE ${HDF5_CXX_LIBRARIES})
slipbench_test(falsify_test tests/run/falsify_test.cpp)
add_dependencies(falsify_test slipbench)
target_link_libraries(falsify_test PRIVATE ${HDF5_CXX_LIBRARIES})
slipbench_test(estimate_test tests/run/estimate_test.cpp)
# falsify and estimate --workers: local `slipbench worker` processes (issue 25).
slipbench_test(worker_test tests/run/worker_test.cpp)
add_dependencies(worker_test slipbench)
slipbench_test(stored_runs_test tests/run/stored_runs_test.cpp)
add_dependencies(stored_runs_test slipbench)
target_compile_definitions(stored_runs_test PRIVATE SLIPBENCH_SOURCE_DIR="${CMAKE_CURRENT_SOURCE_DIR}")
add_dependencies(estimate_test slipbench)
slipbench_test(hardening3_test tests/run/hardening3_test.cpp)
add_dependencies(hardening3_test slipbench)
slipbench_test(cmaes_test tests/search/cmaes_test.cpp tests/search/pagmo_oracle.cpp)
target_link_libraries(cmaes_test PRIVATE Pagmo::pagmo)
# pagmo's objects are made and destroyed with Eigen configured as libpagmo
# was built (tests/search/pagmo_oracle.cpp says why).
set_source_files_properties(tests/search/pagmo_oracle.cpp PROPERTIES
  COMPILE_DEFINITIONS EIGEN_MALLOC_ALREADY_ALIGNED=1)
slipbench_test(subset_test tests/search/subset_test.cpp)
add_dependencies(hardening2_test slipbench)
# Issue 21's file findings (NUL paths, damaged groups, outcomes, comments).
slipbench_test(hardening3_files_test tests/run/hardening3_files_test.cpp)
add_dependencies(hardening3_files_test slipbench)
target_link_libraries(hardening3_files_test PRIVATE ${HDF5_CXX_LIBRARIES})
if(SLIPBENCH_PYTHON)
  # Two ctest entries, so that `ctest -j` runs the figure tests (matplotlib
  # and Chromium, most of the time) beside the rest: python_figures takes the
  # files listed, python every other file of tests/python.
  set(SLIPBENCH_PY_FIGURE_TESTS test_plot.py test_trajectory_figures.py test_figure_values.py
      test_page_tables.py)
  set(SLIPBENCH_PY_FIGURE_PATHS "")
  set(SLIPBENCH_PY_IGNORE "")
  foreach(t ${SLIPBENCH_PY_FIGURE_TESTS})
    list(APPEND SLIPBENCH_PY_FIGURE_PATHS ${CMAKE_CURRENT_SOURCE_DIR}/tests/python/${t})
    list(APPEND SLIPBENCH_PY_IGNORE --ignore=${CMAKE_CURRENT_SOURCE_DIR}/tests/python/${t})
  endforeach()
  add_test(NAME python
    COMMAND ${PYTHON_EXECUTABLE} -m pytest -q -p no:cacheprovider ${SLIPBENCH_PY_IGNORE}
            ${CMAKE_CURRENT_SOURCE_DIR}/tests/python
    WORKING_DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR})
  add_test(NAME python_figures
    COMMAND ${PYTHON_EXECUTABLE} -m pytest -q -p no:cacheprovider ${SLIPBENCH_PY_FIGURE_PATHS}
    WORKING_DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR})
  set_tests_properties(python python_figures PROPERTIES LABELS "slow;python"
    ENVIRONMENT "PYTHONPATH=${SLIPBENCH_PYTHON_DIR};SLIPBENCH=$<TARGET_FILE:slipbench>")
  # docs/INTERFACE.md's tables and docs/MODEL.md's outcomes against the code (issue 15).
  add_test(NAME docs COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/tests/docs_test.py ${CMAKE_CURRENT_SOURCE_DIR} ${CMAKE_BINARY_DIR})
  set_tests_properties(docs PROPERTIES LABELS unit ENVIRONMENT PYTHONPATH=${CMAKE_BINARY_DIR}/python)
  # examples/robustness.ipynb executed headless, every cell (issue 24).
  add_test(NAME notebook COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/tests/notebook_test.py ${CMAKE_CURRENT_SOURCE_DIR} ${CMAKE_BINARY_DIR})
  set_tests_properties(notebook PROPERTIES LABELS "slow;python"
    ENVIRONMENT "PYTHONPATH=${SLIPBENCH_PYTHON_DIR}")
  # The folders as layers, no include cycle between them (issue 23).
  add_test(NAME layering COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/tests/layering_test.py ${CMAKE_CURRENT_SOURCE_DIR})
  set_tests_properties(layering PROPERTIES LABELS unit)
endif()

# Start the longest tests first: a fresh build directory has no ctest cost
# data, and ctest -j2 otherwise starts them in number order, leaving the
# Python figures (minutes) to run alone at the end. COST is ctest's own
# ordering hint (seconds, roughly as measured in CI).
foreach(t python_figures python readme studies_quick hardening_test)
  if(TEST ${t})
    set_tests_properties(${t} PROPERTIES COST 200)
  endif()
endforeach()

# The slow tier: whole studies, fault injection through the binary, fuzzing
# (tens of seconds each); `make test` runs both tiers.
set_tests_properties(hardening_test hardening2_test simulation_test fuzz_test stored_runs_test PROPERTIES
  LABELS slow)
