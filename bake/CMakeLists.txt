# The baker: light image -> beams -> sections -> sparse VDB grids. main.cpp is thin.
file(GLOB BAKE_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
list(REMOVE_ITEM BAKE_SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/main.cpp)
add_library(caustic_bake STATIC ${BAKE_SOURCES})
target_link_libraries(caustic_bake PUBLIC caustic_scene PRIVATE CLI11::CLI11)
# NanoVDB's ZIP and BLOSC file codecs (bake/nanovdb_io.h), defined for every user of its IO.h alike.
find_package(ZLIB REQUIRED)
find_library(CAUSTICS_BLOSC_LIBRARY blosc REQUIRED)
target_compile_definitions(caustic_bake PUBLIC NANOVDB_USE_ZIP NANOVDB_USE_BLOSC)
target_link_libraries(caustic_bake PUBLIC ZLIB::ZLIB ${CAUSTICS_BLOSC_LIBRARY})
add_executable(caustic-bake main.cpp)
target_link_libraries(caustic-bake PRIVATE caustic_bake CLI11::CLI11)
