# Concept layer (model + trainer), Eigen only; the trainer's two hot products have an AVX2 + FMA
# form (dense_kernels_avx2.cc) chosen at run time, built wherever the compiler targets x86-64.
add_library(ct_concept
  concept_layer.cc
  dense_kernels.cc
  feature_transform.cc
  held_out.cc
  trainer.cc)
target_link_libraries(ct_concept
  PUBLIC ct_source_tree Eigen3::Eigen absl::status absl::statusor
  PRIVATE absl::strings)
include(CheckCXXCompilerFlag)
check_cxx_compiler_flag("-mavx2 -mfma" CT_COMPILER_TARGETS_AVX2)
if(CMAKE_SYSTEM_PROCESSOR MATCHES "x86_64|AMD64" AND CT_COMPILER_TARGETS_AVX2)
  target_sources(ct_concept PRIVATE dense_kernels_avx2.cc)
  set_source_files_properties(dense_kernels_avx2.cc PROPERTIES COMPILE_OPTIONS "-mavx2;-mfma")
  target_compile_definitions(ct_concept PRIVATE CT_HAVE_AVX2_KERNELS)
endif()
