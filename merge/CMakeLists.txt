# caustic-merge: the shards of one bake into its caustics file (the merge itself is in the bake library).
add_executable(caustic-merge main.cpp)
target_link_libraries(caustic-merge PRIVATE caustic_bake CLI11::CLI11)
