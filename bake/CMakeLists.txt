# The baker: light image -> beams -> sections -> sparse VDB grids. main.cpp is thin.
file(GLOB BAKE_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
list(REMOVE_ITEM BAKE_SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/main.cpp)
add_library(caustic_bake STATIC ${BAKE_SOURCES})
target_link_libraries(caustic_bake PUBLIC caustic_scene PRIVATE CLI11::CLI11)
add_executable(caustic-bake main.cpp)
target_link_libraries(caustic-bake PRIVATE caustic_bake CLI11::CLI11)
