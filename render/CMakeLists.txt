# The renderer: eye rays, direct light, caustic lookups from the baked grids, image output.
file(GLOB RENDER_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
list(REMOVE_ITEM RENDER_SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/main.cpp)
add_library(caustic_render STATIC ${RENDER_SOURCES})
# Images through OpenEXR and libpng (scene/image_files.h), not OpenImageIO: its start-up.
target_link_libraries(caustic_render PUBLIC caustic_scene)
add_executable(caustic-render main.cpp)
target_link_libraries(caustic-render PRIVATE caustic_render CLI11::CLI11)
