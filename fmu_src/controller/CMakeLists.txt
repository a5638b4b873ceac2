# Builds Controller.fmu's binary from the sources/ of an exported Controller.fmu (design/export.py
# packs this file there with the flat sources, the generated controller_variables.h and guid.h):
#   unzip Controller.fmu -d ctl && cmake -S ctl/sources -B build && cmake --build build
#   -> build/Controller.fmu: ctl/'s modelDescription.xml, its binaries and the one built here
# (binaries/linux64, win64, darwin64 in FMI 2; x86_64-linux, x86_64-windows, ... in FMI 3).
# Options: -DCONTROLLER_FMI_VERSION=2|3  (default: the version whose glue the sources carry)
#          -DCONTROLLER_FMU_DIR=dir      the unzipped FMU (default: the parent of this directory)
#          -DCONTROLLER_SANITIZE=ON      AddressSanitizer + UndefinedBehaviorSanitizer
# Cross builds (e.g. -DCMAKE_SYSTEM_NAME=Windows -DCMAKE_C_COMPILER=x86_64-w64-mingw32-gcc) work
# the same: nothing is generated at build time.
cmake_minimum_required(VERSION 3.16)
project(Controller LANGUAGES C)

set(src "${CMAKE_CURRENT_SOURCE_DIR}")
# the variables table is generated per controller file: only an exported FMU's sources/ have it
foreach(f controller_variables.h guid.h controller_law.c model.c fmi_instance.c)
  if(NOT EXISTS "${src}/${f}")
    message(FATAL_ERROR "${src}/${f} is missing: configure the sources/ of a Controller.fmu written by "
                        "`hoverfmu export`")
  endif()
endforeach()
if(EXISTS "${src}/fmi2Functions.c" AND NOT EXISTS "${src}/fmi3Functions.c")
  set(default_fmi 2)
elseif(EXISTS "${src}/fmi3Functions.c" AND NOT EXISTS "${src}/fmi2Functions.c")
  set(default_fmi 3)
else()
  set(default_fmi "")
endif()
set(CONTROLLER_FMI_VERSION "${default_fmi}" CACHE STRING "FMI version of the FMU: 2 or 3")
if(NOT CONTROLLER_FMI_VERSION MATCHES "^[23]$")
  message(FATAL_ERROR "CONTROLLER_FMI_VERSION must be 2 or 3 (the sources carry fmi2Functions.c or fmi3Functions.c), "
                      "not '${CONTROLLER_FMI_VERSION}'")
endif()
get_filename_component(parent "${src}" DIRECTORY)
set(CONTROLLER_FMU_DIR "${parent}" CACHE PATH "The unzipped Controller.fmu (modelDescription.xml, binaries/)")
option(CONTROLLER_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)

if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release)
endif()
set(CMAKE_C_STANDARD 99)
set(CMAKE_C_STANDARD_REQUIRED ON)

set(fmi fmi${CONTROLLER_FMI_VERSION})
add_library(Controller SHARED fmi_instance.c ${fmi}Functions.c model.c controller_law.c)
target_include_directories(Controller PRIVATE "${src}")
# no SONAME: binaries of one model identifier (FMI 2 and 3, other controllers) must not alias in a process
set_target_properties(Controller PROPERTIES PREFIX "" C_VISIBILITY_PRESET hidden NO_SONAME ON)
if(CMAKE_C_COMPILER_ID MATCHES "GNU|Clang")
  target_compile_options(Controller PRIVATE -Wall -Wextra -Wno-unused-parameter)
  if(NOT APPLE)
    target_link_options(Controller PRIVATE -static-libgcc)
  endif()
  if(WIN32)
    target_link_options(Controller PRIVATE -static)   # no MinGW runtime DLLs needed at run time
  endif()
endif()
if(CONTROLLER_SANITIZE)
  target_compile_options(Controller PRIVATE -fsanitize=address,undefined -fno-omit-frame-pointer
                                            -fno-sanitize-recover=undefined)
  target_link_options(Controller PRIVATE -fsanitize=address,undefined)
endif()
find_library(MATH_LIBRARY m)
if(MATH_LIBRARY)
  target_link_libraries(Controller PRIVATE ${MATH_LIBRARY})
endif()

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
if(CONTROLLER_FMI_VERSION EQUAL 3)
  set(platform ${arch}-${os3})
endif()
set(CONTROLLER_PLATFORM "${platform}" CACHE INTERNAL "binaries/ directory of the binary built here")

# The FMU: the unzipped one's modelDescription.xml and binaries, this binary, these sources.
set(stage "${CMAKE_CURRENT_BINARY_DIR}/fmu")
file(GLOB source_files RELATIVE "${src}" "${src}/*.c" "${src}/*.h" "${src}/*.xml" "${src}/CMakeLists.txt")
file(GLOB fmi_headers RELATIVE "${src}" "${src}/${fmi}/*.h")
set(copy_binaries "")
if(EXISTS "${CONTROLLER_FMU_DIR}/binaries")
  set(copy_binaries COMMAND ${CMAKE_COMMAND} -E copy_directory "${CONTROLLER_FMU_DIR}/binaries" "${stage}/binaries")
endif()
add_custom_command(
  OUTPUT "${CMAKE_CURRENT_BINARY_DIR}/Controller.fmu"
  COMMAND ${CMAKE_COMMAND} -E rm -rf "${stage}"
  COMMAND ${CMAKE_COMMAND} -E make_directory "${stage}/sources/${fmi}"
  ${copy_binaries}
  COMMAND ${CMAKE_COMMAND} -E make_directory "${stage}/binaries/${platform}"
  COMMAND ${CMAKE_COMMAND} -E copy "${CONTROLLER_FMU_DIR}/modelDescription.xml" "${stage}/"
  COMMAND ${CMAKE_COMMAND} -E copy "$<TARGET_FILE:Controller>" "${stage}/binaries/${platform}/"
  COMMAND ${CMAKE_COMMAND} -E copy ${source_files} "${stage}/sources/"
  COMMAND ${CMAKE_COMMAND} -E copy ${fmi_headers} "${stage}/sources/${fmi}/"
  COMMAND ${CMAKE_COMMAND} -E chdir "${stage}" ${CMAKE_COMMAND} -E tar cf "${CMAKE_CURRENT_BINARY_DIR}/Controller.fmu"
          --format=zip modelDescription.xml binaries sources
  DEPENDS Controller "${CONTROLLER_FMU_DIR}/modelDescription.xml"
  WORKING_DIRECTORY "${src}"
  COMMENT "Packaging Controller.fmu (FMI ${CONTROLLER_FMI_VERSION}, ${platform})")
add_custom_target(fmu ALL DEPENDS "${CMAKE_CURRENT_BINARY_DIR}/Controller.fmu")
