# The quadcbf flight library. Written by `quadcbf generate` (codegen/library.py) from
# manifest.json's "flight_library": never edit by hand (docs/flight-library.md).
#
#   host:       cmake -S . -B build && cmake --build build && build/quadcbf_example
#   Cortex-M7:  cmake -S . -B build-m7 -DCMAKE_TOOLCHAIN_FILE=cmake/arm-none-eabi.cmake
#               cmake --build build-m7
#
# Targets:
#   quadcbf               static library: the closed-form controllers, the MPCs' SQP
#                         solvers, their QP step and DAQP
#   quadcbf_example       example/main.c
#   quadcbf_freestanding  bare metal with QUADCBF_NO_HEAP only: example/freestanding.c, every
#                         function of the library linked with no start files; the link
#                         fails if the library pulls in the C library's heap or printf
# Strict C11 (no GNU extensions), no floating-point contraction, never -ffast-math: the
# results are the bits of the harness's build.
cmake_minimum_required(VERSION 3.13)
project(quadcbf LANGUAGES C)

if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
if(CMAKE_SYSTEM_NAME STREQUAL "Generic")
  set(QUADCBF_BARE_METAL ON)
else()
  set(QUADCBF_BARE_METAL OFF)
endif()
# QUADCBF_NO_HEAP: DAQP's references to malloc and free resolve to never-allocating stubs
# (-Wl,--wrap=malloc,--wrap=free on every executable that links quadcbf, which so has no
# malloc of the C library's): on by default on bare metal.
option(QUADCBF_NO_HEAP "No heap: malloc and free wrapped onto stubs" ${QUADCBF_BARE_METAL})
option(QUADCBF_EXAMPLE "Build example/main.c" ON)

string(TOUPPER "${CMAKE_BUILD_TYPE}" QUADCBF_BUILD_TYPE)
if("${CMAKE_C_FLAGS} ${CMAKE_C_FLAGS_${QUADCBF_BUILD_TYPE}}" MATCHES "fast-math|-Ofast")
  message(FATAL_ERROR "quadcbf: -ffast-math or -Ofast changes the controllers' results")
endif()

# The generated controllers (manifest.json: flight_library.functions) and the onboard steps' model constants
set(QUADCBF_GENERATED_SOURCES
  quadcbf_cbf2d.c
  quadcbf_cbf3d.c
  quadcbf_mpc_cbf.c
  quadcbf_mpc_cbf_cont.c
  quadcbf_mpc_cbf_rk4.c
  quadcbf_mpc_dc.c
  quadcbf_mpc_dc_rk4.c
  quadcbf_controllers.c
)

# Hand-written flight C (copied from codegen/flight/)
set(QUADCBF_FLIGHT_SOURCES
  qp_daqp.c
  quadcbf_cbf_step.c
  quadcbf_detour.c
  quadcbf_mpc_step.c
  quadcbf_obstacles.c
)

# DAQP 0.5.1 (MIT: daqp/LICENSE), the QP solver of the MPCs
set(QUADCBF_DAQP_SOURCES
  daqp/api.c
  daqp/auxiliary.c
  daqp/bnb.c
  daqp/daqp.c
  daqp/daqp_prox.c
  daqp/factorization.c
  daqp/utils.c
)

add_library(quadcbf STATIC
  ${QUADCBF_GENERATED_SOURCES} ${QUADCBF_FLIGHT_SOURCES} ${QUADCBF_DAQP_SOURCES})
target_include_directories(quadcbf PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
set_target_properties(quadcbf PROPERTIES
  C_STANDARD 11 C_STANDARD_REQUIRED ON C_EXTENSIONS OFF)
if(CMAKE_C_COMPILER_ID MATCHES "GNU|Clang")
  target_compile_options(quadcbf PRIVATE -ffp-contract=off)
endif()
if(NOT MSVC)
  target_link_libraries(quadcbf PUBLIC m)
endif()
if(QUADCBF_NO_HEAP)
  target_compile_definitions(quadcbf PRIVATE QUADCBF_QP_NO_HEAP)
  target_link_options(quadcbf INTERFACE "LINKER:--wrap=malloc" "LINKER:--wrap=free")
endif()

if(QUADCBF_EXAMPLE)
  add_executable(quadcbf_example example/main.c)
  target_link_libraries(quadcbf_example PRIVATE quadcbf)
  set_target_properties(quadcbf_example PROPERTIES
    C_STANDARD 11 C_STANDARD_REQUIRED ON C_EXTENSIONS OFF)
endif()

if(QUADCBF_BARE_METAL AND QUADCBF_NO_HEAP)
  add_executable(quadcbf_freestanding example/freestanding.c)
  target_link_libraries(quadcbf_freestanding PRIVATE quadcbf)
  set_target_properties(quadcbf_freestanding PROPERTIES
    C_STANDARD 11 C_STANDARD_REQUIRED ON C_EXTENSIONS OFF)
  target_link_options(quadcbf_freestanding PRIVATE -nostartfiles "LINKER:--gc-sections"
    "LINKER:--entry=main" "${CMAKE_CURRENT_SOURCE_DIR}/cmake/no-heap.ld")
endif()
