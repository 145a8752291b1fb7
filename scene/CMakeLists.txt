# Scene library shared by the baker and the renderer: scene model, JSON loading and validation,
# Embree ray queries, optics.
file(GLOB SCENE_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_library(caustic_scene STATIC ${SCENE_SOURCES})
target_include_directories(caustic_scene PUBLIC ${CMAKE_SOURCE_DIR})
target_link_libraries(caustic_scene PUBLIC OpenVDB::openvdb embree TBB::tbb nlohmann_json::nlohmann_json
                      PRIVATE tinyobjloader::tinyobjloader TinyGLTF::TinyGLTF OpenEXR::OpenEXR PNG::PNG)
target_compile_definitions(caustic_scene PUBLIC CAUSTICS_VERSION="${PROJECT_VERSION}")
