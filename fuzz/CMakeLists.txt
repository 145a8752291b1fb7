# libFuzzer targets for the scene parser (issue part 5) and the glTF reader (issue 31). A separate
# small CMake project, built by tools/fuzz into build-fuzz/ with clang:
#
#   CXX=clang++ cmake -S fuzz -B build-fuzz -G Ninja && cmake --build build-fuzz
#
# It compiles the parser's sources (scene/scene_json.cpp, mesh_obj.cpp, scene.cpp, errors.cpp, and
# density_field.cpp and vdb_file_check.cpp for heterogeneous media, spectrum.cpp for light spectra) directly, all instrumented with
# -fsanitize=fuzzer,address,undefined; of the project's libraries only OpenVDB's (which reads a
# medium's density grid) and TBB are linked, uninstrumented (no Embree).
#
# gltf_fuzzer compiles the glTF reader (scene/scene_gltf.cpp, gltf_reader.cpp, gltf_animation.cpp) and tinygltf's
# implementation itself (gltf_fuzzer_tinygltf.cpp: Debian's header, without stb_image, which the
# reader never calls), all instrumented; it does not link Debian's libtinygltf.so.
cmake_minimum_required(VERSION 3.20)
project(caustics_fuzz LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE RelWithDebInfo)
endif()
if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
  message(FATAL_ERROR "the fuzzer needs clang (libFuzzer): configure with CXX=clang++")
endif()

get_filename_component(CAUSTICS_ROOT "${CMAKE_CURRENT_SOURCE_DIR}/.." ABSOLUTE)

find_package(nlohmann_json 3 REQUIRED)
find_package(tinyobjloader REQUIRED)

set(FUZZ_SANITIZERS -fsanitize=fuzzer,address,undefined -fno-sanitize-recover=undefined -fno-omit-frame-pointer)

add_executable(scene_parser_fuzzer
  scene_parser_fuzzer.cpp
  ${CAUSTICS_ROOT}/scene/scene_json.cpp
  ${CAUSTICS_ROOT}/scene/mesh_obj.cpp
  ${CAUSTICS_ROOT}/scene/input_file.cpp
  ${CAUSTICS_ROOT}/scene/errors.cpp
  ${CAUSTICS_ROOT}/scene/scene.cpp
  ${CAUSTICS_ROOT}/scene/density_field.cpp
  ${CAUSTICS_ROOT}/scene/vdb_file_check.cpp
  ${CAUSTICS_ROOT}/scene/spectrum.cpp)
target_include_directories(scene_parser_fuzzer PRIVATE ${CAUSTICS_ROOT})
target_include_directories(scene_parser_fuzzer SYSTEM PRIVATE /usr/include/Imath)
target_compile_definitions(scene_parser_fuzzer PRIVATE
  CAUSTIC_FUZZ_MESH_DIR="${CMAKE_CURRENT_SOURCE_DIR}/meshes"
  CAUSTICS_VERSION="fuzz")
target_compile_options(scene_parser_fuzzer PRIVATE ${FUZZ_SANITIZERS} -Wall -Wextra -Wno-unused-parameter)
target_link_options(scene_parser_fuzzer PRIVATE ${FUZZ_SANITIZERS})
target_link_libraries(scene_parser_fuzzer PRIVATE nlohmann_json::nlohmann_json tinyobjloader::tinyobjloader openvdb tbb Imath-3_1)

add_executable(gltf_fuzzer
  gltf_fuzzer.cpp
  gltf_fuzzer_tinygltf.cpp
  ${CAUSTICS_ROOT}/scene/scene_gltf.cpp
  ${CAUSTICS_ROOT}/scene/gltf_reader.cpp
  ${CAUSTICS_ROOT}/scene/gltf_animation.cpp
  ${CAUSTICS_ROOT}/scene/input_file.cpp
  ${CAUSTICS_ROOT}/scene/errors.cpp
  ${CAUSTICS_ROOT}/scene/scene.cpp
  ${CAUSTICS_ROOT}/scene/density_field.cpp
  ${CAUSTICS_ROOT}/scene/vdb_file_check.cpp
  ${CAUSTICS_ROOT}/scene/spectrum.cpp)
target_include_directories(gltf_fuzzer PRIVATE ${CAUSTICS_ROOT} ${CAUSTICS_ROOT}/scene)
target_include_directories(gltf_fuzzer SYSTEM PRIVATE /usr/include/Imath)
# Every TU of the target sees tinygltf without stb_image (TinyGLTF's default image callbacks are
# then null; scene_gltf.cpp installs its own loader before loading, as in the shipped build).
target_compile_definitions(gltf_fuzzer PRIVATE
  TINYGLTF_NO_STB_IMAGE TINYGLTF_NO_STB_IMAGE_WRITE
  CAUSTIC_FUZZ_GLTF_DIR="${CMAKE_CURRENT_SOURCE_DIR}/gltf_files"
  CAUSTICS_VERSION="fuzz")
target_compile_options(gltf_fuzzer PRIVATE ${FUZZ_SANITIZERS} -Wall -Wextra -Wno-unused-parameter)
target_link_options(gltf_fuzzer PRIVATE ${FUZZ_SANITIZERS})
target_link_libraries(gltf_fuzzer PRIVATE nlohmann_json::nlohmann_json openvdb tbb Imath-3_1)
