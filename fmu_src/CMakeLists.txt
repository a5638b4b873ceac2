# Builds InsectHover.fmu (Model Exchange + Co-Simulation) without Python:
#   cmake -S fmu_src -B build && cmake --build build     ->  build/InsectHover.fmu (FMI 2.0)
# Options: -DINSECT_FMI_VERSION=3                  the FMI 3.0 FMU instead (same model, same names)
#          -DINSECT_START_VALUES=file              ("name = value" lines: a species' start values)
#          -DINSECT_EXTRA_BINARY=dir/InsectHover.dll  another platform's binary of the same sources and
#                                                  start values, packed as binaries/<INSECT_EXTRA_PLATFORM>
cmake_minimum_required(VERSION 3.16)
project(InsectHover LANGUAGES C)

set(INSECT_START_VALUES "" CACHE FILEPATH "File of 'name = value' start values overriding variables.h")
option(INSECT_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
set(INSECT_FMI_VERSION 2 CACHE STRING "FMI version of the FMU: 2 or 3")
set(INSECT_EXTRA_BINARY "" CACHE FILEPATH "A cross-built binary to pack into the FMU as well")
set(INSECT_EXTRA_PLATFORM "win64" CACHE STRING "Platform directory of INSECT_EXTRA_BINARY")
if(NOT INSECT_FMI_VERSION MATCHES "^[23]$")
  message(FATAL_ERROR "INSECT_FMI_VERSION must be 2 or 3, not '${INSECT_FMI_VERSION}'")
endif()

if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release)
endif()
set(CMAKE_C_STANDARD 99)
set(CMAKE_C_STANDARD_REQUIRED ON)

set(fmi fmi${INSECT_FMI_VERSION})
set(MODEL_SOURCES model.c kinematics.c aero.c quadrature.c fmi_instance.c ${fmi}Functions.c)
set(FMI_HEADERS fmi2/fmi2Functions.h fmi2/fmi2FunctionTypes.h fmi2/fmi2TypesPlatform.h)
if(INSECT_FMI_VERSION EQUAL 3)
  set(FMI_HEADERS fmi3/fmi3Functions.h fmi3/fmi3FunctionTypes.h fmi3/fmi3PlatformTypes.h)
endif()
set(MODEL_HEADERS model.h kinematics.h aero.h quadrature.h variables.h names.h nominals.h fmi_states.h fmi_instance.h
    ${FMI_HEADERS})

# A GUID that changes with every distinct build input (sources and start values).
set(guid_inputs ${MODEL_SOURCES} ${MODEL_HEADERS} gen_model_description.c CMakeLists.txt)
set(content "")
foreach(f IN LISTS guid_inputs)
  file(READ "${CMAKE_CURRENT_SOURCE_DIR}/${f}" text)
  string(APPEND content "${text}")
  set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/${f}")
endforeach()
if(INSECT_START_VALUES)
  file(READ "${INSECT_START_VALUES}" text)
  string(APPEND content "${text}")
  set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS "${INSECT_START_VALUES}")
endif()
string(APPEND content "fmi=${INSECT_FMI_VERSION}")
string(MD5 h "${content}")
string(SUBSTRING "${h}" 0 8 g1)
string(SUBSTRING "${h}" 8 4 g2)
string(SUBSTRING "${h}" 12 4 g3)
string(SUBSTRING "${h}" 16 4 g4)
string(SUBSTRING "${h}" 20 12 g5)
set(INSECT_GUID "{${g1}-${g2}-${g3}-${g4}-${g5}}")

# binaries/<platform>: FMI 2 names (linux64, win64, darwin64), FMI 3 names (x86_64-linux, ...)
if(CMAKE_SYSTEM_NAME STREQUAL "Windows")
  set(os win)
  set(os3 windows)
elseif(CMAKE_SYSTEM_NAME STREQUAL "Darwin")
  set(os darwin)
  set(os3 darwin)
else()
  set(os linux)
  set(os3 linux)
endif()
if(CMAKE_SIZEOF_VOID_P EQUAL 8)
  set(platform ${os}64)
  if(CMAKE_SYSTEM_PROCESSOR MATCHES "^(aarch64|arm64|ARM64)$")
    set(arch aarch64)
  else()
    set(arch x86_64)
  endif()
else()
  set(platform ${os}32)
  set(arch x86)
endif()
if(INSECT_FMI_VERSION EQUAL 3)
  set(platform ${arch}-${os3})
endif()

set(gen_dir "${CMAKE_CURRENT_BINARY_DIR}/generated")
file(MAKE_DIRECTORY "${gen_dir}")
if(CMAKE_CROSSCOMPILING)
  # the generator runs here: compile and run it with the build machine's compiler at configure time
  set(INSECT_HOST_CC "cc" CACHE STRING "The build machine's C compiler (cross builds)")
  execute_process(COMMAND ${INSECT_HOST_CC} -std=c99 -O1 -I "${CMAKE_CURRENT_SOURCE_DIR}"
                          "${CMAKE_CURRENT_SOURCE_DIR}/gen_model_description.c" -o "${CMAKE_CURRENT_BINARY_DIR}/gen_host" -lm
                  RESULT_VARIABLE rc)
  if(NOT rc EQUAL 0)
    message(FATAL_ERROR "could not compile gen_model_description with the host compiler ${INSECT_HOST_CC}")
  endif()
  execute_process(COMMAND "${CMAKE_CURRENT_BINARY_DIR}/gen_host" "${INSECT_GUID}" "${gen_dir}" ${INSECT_FMI_VERSION}
                          ${INSECT_START_VALUES} RESULT_VARIABLE rc)
  if(NOT rc EQUAL 0)
    message(FATAL_ERROR "gen_model_description failed")
  endif()
else()
  add_executable(gen_model_description gen_model_description.c)
  target_include_directories(gen_model_description PRIVATE "${CMAKE_CURRENT_SOURCE_DIR}")
  add_custom_command(
    OUTPUT "${gen_dir}/modelDescription.xml" "${gen_dir}/start_values.h" "${gen_dir}/guid.h"
    COMMAND gen_model_description "${INSECT_GUID}" "${gen_dir}" ${INSECT_FMI_VERSION} ${INSECT_START_VALUES}
    DEPENDS gen_model_description ${INSECT_START_VALUES}
    COMMENT "Generating modelDescription.xml (GUID ${INSECT_GUID})")
endif()

add_library(InsectHover SHARED ${MODEL_SOURCES} "${gen_dir}/start_values.h" "${gen_dir}/guid.h")
target_include_directories(InsectHover PRIVATE "${CMAKE_CURRENT_SOURCE_DIR}" "${gen_dir}")
# no SONAME: FMU binaries of one model identifier (FMI 2 and 3, other builds) must not alias in a process
set_target_properties(InsectHover PROPERTIES PREFIX "" C_VISIBILITY_PRESET hidden NO_SONAME ON)
if(CMAKE_C_COMPILER_ID MATCHES "GNU|Clang")
  # -fno-math-errno: the model never reads errno, and without it sqrt cannot be vectorized
  # (the blade-element loop in aero.c); the results are the same, sqrt is exact either way.
  # -funroll-loops: the short fixed loops (blade elements, the integrator's stages) without their
  # loop overhead; the same operations in the same order, so the same results.
  target_compile_options(InsectHover PRIVATE -Wall -Wextra -Wno-unused-parameter -fno-math-errno -funroll-loops)
  if(CMAKE_SYSTEM_NAME STREQUAL "Linux")
    # the math functions at their glibc 2.2.5 versions, so that the binary loads on glibc >= 2.17 (names.h)
    target_compile_definitions(InsectHover PRIVATE INSECT_OLD_GLIBC_MATH=1)
  endif()
  if(NOT APPLE)
    target_link_options(InsectHover PRIVATE -static-libgcc)
  endif()
  if(WIN32)
    target_link_options(InsectHover PRIVATE -static)   # no MinGW runtime DLLs needed at run time
  endif()
endif()
if(INSECT_SANITIZE)
  target_compile_options(InsectHover PRIVATE -fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  target_link_options(InsectHover PRIVATE -fsanitize=address,undefined)
endif()
find_library(MATH_LIBRARY m)
if(MATH_LIBRARY)
  target_link_libraries(InsectHover PRIVATE ${MATH_LIBRARY})
endif()

# Assemble and zip the FMU: modelDescription.xml, the binaries and the C sources.
set(stage "${CMAKE_CURRENT_BINARY_DIR}/fmu")
set(extra_commands "")
if(INSECT_EXTRA_BINARY)
  set(extra_commands
      COMMAND ${CMAKE_COMMAND} -E make_directory "${stage}/binaries/${INSECT_EXTRA_PLATFORM}"
      COMMAND ${CMAKE_COMMAND} -E copy "${INSECT_EXTRA_BINARY}" "${stage}/binaries/${INSECT_EXTRA_PLATFORM}/")
endif()
set(build_description "")
if(INSECT_FMI_VERSION EQUAL 3)
  set(build_description COMMAND ${CMAKE_COMMAND} -E copy "${gen_dir}/buildDescription.xml" "${stage}/sources/")
endif()
add_custom_command(
  OUTPUT "${CMAKE_CURRENT_BINARY_DIR}/InsectHover.fmu"
  COMMAND ${CMAKE_COMMAND} -E rm -rf "${stage}"
  COMMAND ${CMAKE_COMMAND} -E make_directory "${stage}/binaries/${platform}" "${stage}/sources/${fmi}"
  COMMAND ${CMAKE_COMMAND} -E copy "${gen_dir}/modelDescription.xml" "${stage}/"
  COMMAND ${CMAKE_COMMAND} -E copy "$<TARGET_FILE:InsectHover>" "${stage}/binaries/${platform}/"
  ${extra_commands}
  COMMAND ${CMAKE_COMMAND} -E copy ${MODEL_SOURCES} model.h kinematics.h aero.h quadrature.h variables.h names.h
          nominals.h fmi_states.h fmi_instance.h "${gen_dir}/start_values.h" "${gen_dir}/guid.h" "${stage}/sources/"
  ${build_description}
  COMMAND ${CMAKE_COMMAND} -E copy ${FMI_HEADERS} "${stage}/sources/${fmi}/"
  COMMAND ${CMAKE_COMMAND} -E chdir "${stage}" ${CMAKE_COMMAND} -E tar cf "${CMAKE_CURRENT_BINARY_DIR}/InsectHover.fmu"
          --format=zip modelDescription.xml binaries sources
  DEPENDS InsectHover "${gen_dir}/modelDescription.xml" ${INSECT_EXTRA_BINARY}
  WORKING_DIRECTORY "${CMAKE_CURRENT_SOURCE_DIR}"
  COMMENT "Packaging InsectHover.fmu (FMI ${INSECT_FMI_VERSION}, ${platform})")
add_custom_target(fmu ALL DEPENDS "${CMAKE_CURRENT_BINARY_DIR}/InsectHover.fmu")
