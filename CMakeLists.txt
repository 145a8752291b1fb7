cmake_minimum_required(VERSION 3.20)
project(caustics VERSION 0.1.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()

option(CAUSTICS_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
if(CAUSTICS_SANITIZE)
  # UBSan without its alignment, null and object-size checks: they instrument every pointer use,
  # and cost most of UBSan's compile time (bake/baker.cpp at -O1 -g1: 14.1 s with all of UBSan,
  # 9.5 s without alignment and null, 8.0 s with ASan alone; issue 31, CI within 40 minutes). A
  # null dereference still stops the test (SIGSEGV, with ASan's stack), ASan covers object bounds,
  # and x86-64 loads need no alignment; the checks kept are the ones this code's arithmetic needs
  # (signed overflow, shifts, bounds, enum and bool values, vptr for the sinks' downcasts, ...).
  add_compile_options(-fsanitize=address,undefined -fno-sanitize=alignment,null,object-size -fno-omit-frame-pointer)
  add_link_options(-fsanitize=address,undefined -fno-sanitize=alignment,null,object-size)
  # -O1 -g1 (line tables: symbolized stacks with file:line) instead of RelWithDebInfo's -O2 -g:
  # measured on bake/baker.cpp (2 cores), 5 min 12 s with -O2 -g, 3 min 8 s with -O2 -g1, 2 min 28 s
  # with -O1 -g1; full debug info of the OpenVDB templates is most of the sanitizer build's time.
  set(CMAKE_CXX_FLAGS_RELWITHDEBINFO "-O1 -g1 -DNDEBUG")
endif()

# OpenVDB ships its Find module in this folder on Debian 12 (it needs libboost-iostreams-dev).
list(APPEND CMAKE_MODULE_PATH /usr/lib/x86_64-linux-gnu/cmake/OpenVDB)
find_package(OpenVDB REQUIRED)
find_package(embree 3 REQUIRED)
find_package(TBB REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
find_package(CLI11 REQUIRED)
find_package(tinyobjloader REQUIRED)
# Debian's libtinygltf-dev: the shared library (with its own stb_image) and its CMake config.
find_package(TinyGLTF CONFIG REQUIRED)
find_package(OpenImageIO CONFIG REQUIRED)
# The renderer's images and the read-back check (render/image_output.cpp, scene/image_check.cpp).
find_package(OpenEXR CONFIG REQUIRED)
find_package(PNG REQUIRED)
# OpenImageIO's config lists /usr/include/opencv4, which does not exist without OpenCV's headers.
foreach(_oiio_target OpenImageIO::OpenImageIO OpenImageIO::OpenImageIO_Util)
  if(TARGET ${_oiio_target})
    foreach(_prop INTERFACE_INCLUDE_DIRECTORIES INTERFACE_SYSTEM_INCLUDE_DIRECTORIES)
      get_target_property(_dirs ${_oiio_target} ${_prop})
      if(_dirs)
        list(FILTER _dirs EXCLUDE REGEX "opencv4")
        set_target_properties(${_oiio_target} PROPERTIES ${_prop} "${_dirs}")
      endif()
    endforeach()
  endif()
endforeach()

add_compile_options(-Wall -Wextra -Wno-unused-parameter)

add_subdirectory(scene)
add_subdirectory(bake)
add_subdirectory(render)
add_subdirectory(merge)
add_subdirectory(bench)

include(CTest)
if(BUILD_TESTING)
  find_package(GTest REQUIRED)
  add_subdirectory(tests)
endif()
