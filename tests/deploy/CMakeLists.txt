# The Kubernetes manifests, checked as far as the tools here allow (kubectl kustomize, the
# binaries' own flag parsers, protoc for the service configs); docs/DEPLOY.md says what is left.
# Needs kubectl (scripts/setup.sh) and /usr/bin/python3 with python3-yaml; fails, never skips.
# The compose stack itself runs in scripts/compose-test.sh (scripts/test.sh with CT_DOCKER=1).
if(TARGET ctree AND TARGET store_service AND TARGET gateway_service)
  add_test(NAME k8s_manifests_test
    COMMAND ${CT_REFERENCE_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/k8s_manifests_test.py ${CMAKE_SOURCE_DIR}
            ${CMAKE_BINARY_DIR}/bin)
  set_tests_properties(k8s_manifests_test PROPERTIES LABELS "deploy" TIMEOUT 120 COST 5)
endif()
