ct_add_children(${CMAKE_CURRENT_SOURCE_DIR})
