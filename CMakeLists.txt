cmake_minimum_required(VERSION 3.25)
project(concepttree VERSION 0.1.0 LANGUAGES C CXX)

# ConceptTree: an explainable high-level policy for a robot arm.
# The method lives in common/ (no gRPC), services in services/, the CLI in tools/.

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE RelWithDebInfo CACHE STRING "Build type" FORCE)
endif()

option(CT_WERROR "Treat compiler warnings as errors" OFF)
option(CT_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
option(CT_TSAN "Build with ThreadSanitizer (the services' concurrency tests; scripts/test.sh CT_SANITIZE=thread)" OFF)
option(CT_FUZZ "Build the libFuzzer targets in tests/fuzz (clang; scripts/fuzz.sh)" OFF)
option(CT_BUILD_TESTS "Build the tests" ON)
option(CT_BUILD_BENCH "Build the benchmarks" ON)

find_program(CCACHE_PROGRAM ccache)
if(CCACHE_PROGRAM)
  set(CMAKE_CXX_COMPILER_LAUNCHER ${CCACHE_PROGRAM})
  set(CMAKE_C_COMPILER_LAUNCHER ${CCACHE_PROGRAM})
endif()

add_compile_options(-Wall -Wextra
  # OpenCV 4.6 headers mix enums in arithmetic, which C++20 deprecates.
  -Wno-deprecated-enum-enum-conversion)
if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
  # GCC 12 reports false -Wrestrict positives inside std::string's operator+ at -O2
  # (GCC bug 105651); they would break -Werror builds on correct code.
  add_compile_options(-Wno-restrict)
endif()
if(CT_WERROR)
  add_compile_options(-Werror)
endif()
if(CT_SANITIZE)
  # -Wno-maybe-uninitialized: with the sanitizers at -O2, g++ 12 warns inside libstdc++'s
  # std::regex (std::function moves), a false positive known to GCC.
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined
                      -Wno-maybe-uninitialized)
  add_link_options(-fsanitize=address,undefined)
endif()
if(CT_TSAN)
  if(CT_SANITIZE)
    message(FATAL_ERROR "CT_TSAN and CT_SANITIZE cannot be combined (ThreadSanitizer excludes ASan)")
  endif()
  add_compile_options(-fsanitize=thread -fno-omit-frame-pointer)
  add_link_options(-fsanitize=thread)
endif()

if(CT_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
    message(FATAL_ERROR "CT_FUZZ needs clang (cmake -DCMAKE_CXX_COMPILER=clang++); see scripts/fuzz.sh")
  endif()
  # Coverage for libFuzzer in every library; the fuzz targets link -fsanitize=fuzzer.
  add_compile_options(-fsanitize=fuzzer-no-link,address,undefined -fno-omit-frame-pointer)
  add_link_options(-fsanitize=address,undefined)
endif()

set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)
set(CMAKE_LIBRARY_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/lib)
set(CMAKE_ARCHIVE_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/lib)

find_package(absl REQUIRED)
find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(OpenCV 4.6 REQUIRED COMPONENTS core imgproc imgcodecs videoio dnn)
find_package(Protobuf 3.21 REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
find_package(gRPC CONFIG REQUIRED)
find_package(SQLite3 REQUIRED)
find_package(Threads REQUIRED)

# Python with Debian's scientific modules (sklearn, numpy, onnx): the independent
# references the tests compare against. Not the first python3 on PATH.
set(CT_REFERENCE_PYTHON /usr/bin/python3 CACHE FILEPATH "Python interpreter with python3-sklearn")
set(CT_SHARED_DIR ${CMAKE_SOURCE_DIR}/../shared CACHE PATH "Optional shared assets (pretrained test models)")

# Include paths are a usage requirement, not a global setting: the bottom libraries (ct_util,
# the protos, ct_image, ct_concept, ...) link ct_source_tree, so a target sees
# "common/...", "services/..." and the generated "concepttree/v1/*.pb.h" only through the
# libraries it links.
add_library(ct_source_tree INTERFACE)
target_include_directories(ct_source_tree INTERFACE ${CMAKE_SOURCE_DIR} ${CMAKE_BINARY_DIR})

enable_testing()
if(CT_BUILD_TESTS)
  find_package(GTest REQUIRED)
  include(GoogleTest)
endif()

# ct_add_test(NAME name SOURCES a.cc ... LIBS lib ... [LABELS l ...] [FIXTURES f ...])
# FIXTURES: CTest fixtures (set up by another test) that every test case requires.
function(ct_add_test)
  # COST: a rough run time in seconds, so ctest starts the long tests first (a clean clone
  # has no timing history); default 1.
  cmake_parse_arguments(T "" "NAME;COST" "SOURCES;LIBS;LABELS;FIXTURES" ${ARGN})
  if(NOT CT_BUILD_TESTS)
    return()
  endif()
  add_executable(${T_NAME} ${T_SOURCES})
  target_link_libraries(${T_NAME} PRIVATE ${T_LIBS} GTest::gmock GTest::gtest_main)
  set_target_properties(${T_NAME} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/tests)
  # The environment travels through the emulator hook: gtest_discover_tests cannot pass a
  # list-valued ENVIRONMENT property intact, and the emulator also covers discovery.
  set_target_properties(${T_NAME} PROPERTIES CROSSCOMPILING_EMULATOR
    "${CMAKE_COMMAND};-E;env;CT_SOURCE_DIR=${CMAKE_SOURCE_DIR};CT_BINARY_DIR=${CMAKE_BINARY_DIR};CT_PYTHON=${CT_REFERENCE_PYTHON};CT_SHARED_DIR=${CT_SHARED_DIR}")
  set(_props LABELS "${T_LABELS}")
  if(T_FIXTURES)
    list(APPEND _props FIXTURES_REQUIRED "${T_FIXTURES}")
  endif()
  if(T_COST)
    list(APPEND _props COST ${T_COST})
  endif()
  gtest_discover_tests(${T_NAME}
    TEST_PREFIX "${T_NAME}."
    WORKING_DIRECTORY ${CMAKE_BINARY_DIR}
    PROPERTIES ${_props}
    DISCOVERY_TIMEOUT 60)
endfunction()

# ct_add_rooms(room ...): the named sub-folders of the current folder, in the order given — a
# room comes after the rooms whose targets it tests for with if(TARGET ...). A folder with a
# CMakeLists.txt that the list leaves out is an error, so a new room is not silently skipped.
# CT_SKIP_DIRS: folder names to leave out (for building one room while another is torn up).
set(CT_SKIP_DIRS "" CACHE STRING "Sub-folder names to leave out of the build")
function(ct_add_rooms)
  file(GLOB children LIST_DIRECTORIES true ${CMAKE_CURRENT_SOURCE_DIR}/*)
  foreach(child ${children})
    get_filename_component(child_name ${child} NAME)
    if(IS_DIRECTORY ${child} AND EXISTS ${child}/CMakeLists.txt AND NOT child_name IN_LIST ARGN)
      message(FATAL_ERROR "${child} has a CMakeLists.txt but is not in ct_add_rooms() of ${CMAKE_CURRENT_LIST_FILE}")
    endif()
  endforeach()
  foreach(room ${ARGN})
    if(room IN_LIST CT_SKIP_DIRS)
      continue()
    endif()
    if(NOT EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${room}/CMakeLists.txt)
      message(FATAL_ERROR "ct_add_rooms: ${CMAKE_CURRENT_SOURCE_DIR}/${room} has no CMakeLists.txt")
    endif()
    add_subdirectory(${room})
  endforeach()
endfunction()

add_subdirectory(proto)
add_subdirectory(common)
add_subdirectory(tools)
if(EXISTS ${CMAKE_SOURCE_DIR}/services/CMakeLists.txt)
  add_subdirectory(services)
endif()
if(CT_BUILD_TESTS)
  add_subdirectory(tests)
endif()
add_subdirectory(clients/python)  # the Python client package; skipped, with a message, without python3-grpcio
if(CT_BUILD_BENCH)
  find_package(benchmark REQUIRED)
  add_subdirectory(bench)
endif()
