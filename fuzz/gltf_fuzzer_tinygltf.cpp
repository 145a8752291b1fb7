// tinygltf's implementation, compiled into the glTF fuzzer with the sanitizers and coverage
// instrumentation instead of linking Debian's libtinygltf.so (fuzz/CMakeLists.txt): the same
// header, /usr/include/tiny_gltf.h, so the same parser as the shipped library. stb_image is not
// installed and not needed: scene_gltf.cpp sets its own image loader, which decodes nothing
// (TINYGLTF_NO_STB_IMAGE and TINYGLTF_NO_STB_IMAGE_WRITE are defined for the whole target, see
// fuzz/CMakeLists.txt, so that every TU sees the same TinyGLTF class).
#define TINYGLTF_IMPLEMENTATION
#include <tiny_gltf.h>
