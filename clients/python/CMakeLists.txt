# The Python client, package `concepttree` (issue 13): its sources and the gRPC stubs that
# Debian's protoc and grpc_python_plugin generate from proto/concepttree/v1 are staged together
# in this folder of the build tree, so the package imports as one from
# PYTHONPATH=<build>/clients/python and installs from there (pyproject.toml). The proto package
# concepttree.v1 is the client package's sub-package `concepttree.v1`, so the generated modules'
# own imports (`from concepttree.v1 import common_pb2`) resolve as they are. Nothing generated
# is committed. Skipped, with a message, where the interpreter lacks grpc (the C++ build does
# not need it).
set(CT_CLIENT_PYTHON ${CT_REFERENCE_PYTHON} CACHE FILEPATH "Python for the concepttree client (Debian's python3-grpcio)")
find_program(CT_GRPC_PYTHON_PLUGIN grpc_python_plugin)
execute_process(COMMAND ${CT_CLIENT_PYTHON} -c "import grpc, google.protobuf"
  RESULT_VARIABLE ct_py_grpc OUTPUT_QUIET ERROR_QUIET)
if(NOT ct_py_grpc EQUAL 0)
  message(STATUS "Python client skipped: ${CT_CLIENT_PYTHON} cannot import grpc and google.protobuf "
                 "(apt-get install python3-grpcio python3-protobuf)")
  return()
endif()
if(NOT CT_GRPC_PYTHON_PLUGIN)
  message(STATUS "Python client skipped: no grpc_python_plugin (apt-get install protobuf-compiler-grpc)")
  return()
endif()

set(ct_py_out ${CMAKE_CURRENT_BINARY_DIR})
file(GLOB ct_py_protos CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/proto/concepttree/v1/*.proto)
set(ct_py_stubs ${ct_py_out}/concepttree/v1/__init__.py)
foreach(proto ${ct_py_protos})
  get_filename_component(name ${proto} NAME_WE)
  foreach(suffix _pb2.py _pb2.pyi _pb2_grpc.py)
    list(APPEND ct_py_stubs ${ct_py_out}/concepttree/v1/${name}${suffix})
  endforeach()
endforeach()
add_custom_command(OUTPUT ${ct_py_stubs}
  COMMAND protobuf::protoc --proto_path=${CMAKE_SOURCE_DIR}/proto
          --python_out=${ct_py_out} --pyi_out=${ct_py_out} --grpc_python_out=${ct_py_out}
          --plugin=protoc-gen-grpc_python=${CT_GRPC_PYTHON_PLUGIN} ${ct_py_protos}
  COMMAND ${CMAKE_COMMAND} -E touch ${ct_py_out}/concepttree/v1/__init__.py
  DEPENDS ${ct_py_protos}
  COMMENT "Python gRPC stubs of proto/concepttree/v1 (protoc, grpc_python_plugin)"
  VERBATIM)

# The hand-written sources, copied beside the stubs (edit them here, then build).
set(ct_py_sources concepttree/__init__.py concepttree/client.py concepttree/connection.py concepttree/errors.py
    concepttree/images.py concepttree/progress.py concepttree/records.py concepttree/py.typed pyproject.toml)
set(ct_py_staged)
foreach(f ${ct_py_sources})
  add_custom_command(OUTPUT ${ct_py_out}/${f}
    COMMAND ${CMAKE_COMMAND} -E copy ${CMAKE_CURRENT_SOURCE_DIR}/${f} ${ct_py_out}/${f}
    DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${f} VERBATIM)
  list(APPEND ct_py_staged ${ct_py_out}/${f})
endforeach()
add_custom_target(concepttree_python ALL DEPENDS ${ct_py_stubs} ${ct_py_staged})

# The example and the API against a stack the test starts itself (pytest, Debian's python3-pytest).
if(NOT CT_BUILD_TESTS OR NOT TARGET ctree OR NOT TARGET sim_controller OR NOT TARGET gateway_service)
  return()
endif()
execute_process(COMMAND ${CT_CLIENT_PYTHON} -c "import pytest" RESULT_VARIABLE ct_py_pytest OUTPUT_QUIET ERROR_QUIET)
if(NOT ct_py_pytest EQUAL 0)
  message(STATUS "python_client_test skipped: ${CT_CLIENT_PYTHON} cannot import pytest (apt-get install python3-pytest)")
  return()
endif()
add_test(NAME python_client_test
  COMMAND ${CT_CLIENT_PYTHON} -m pytest -q -p no:cacheprovider ${CMAKE_CURRENT_SOURCE_DIR}/tests)
set_tests_properties(python_client_test PROPERTIES LABELS "service;python" TIMEOUT 300 COST 45
  ENVIRONMENT "PYTHONPATH=${ct_py_out};PYTHONDONTWRITEBYTECODE=1;CT_CTREE=$<TARGET_FILE:ctree>;CT_SIM_CONTROLLER=$<TARGET_FILE:sim_controller>;CT_SOURCE_DIR=${CMAKE_SOURCE_DIR}")
