# console_service: the operator console in the browser (docs/CONSOLE.md) — an HTTP server
# (cpp-httplib) on loopback serving a plain HTML/CSS/JS page and a JSON API over the gateway,
# store and policy RPCs. The page is embedded at build time; no build step, no external requests.
set(_web ${CMAKE_CURRENT_SOURCE_DIR}/web/index.html ${CMAKE_CURRENT_SOURCE_DIR}/web/console.js
         ${CMAKE_CURRENT_SOURCE_DIR}/web/console.css)
string(REPLACE ";" "|" _web_arg "${_web}")
add_custom_command(OUTPUT ${CMAKE_CURRENT_BINARY_DIR}/web_assets.cc
  COMMAND ${CMAKE_COMMAND} -DOUT=${CMAKE_CURRENT_BINARY_DIR}/web_assets.cc -DFILES=${_web_arg}
          -P ${CMAKE_CURRENT_SOURCE_DIR}/embed_web.cmake
  DEPENDS ${_web} ${CMAKE_CURRENT_SOURCE_DIR}/embed_web.cmake
  COMMENT "Embedding the console's web page" VERBATIM)
add_library(ct_console console_api.cc console_server.cc ${CMAKE_CURRENT_BINARY_DIR}/web_assets.cc)
target_link_libraries(ct_console PUBLIC ct_grpc ct_service_common PkgConfig::CPPHTTPLIB nlohmann_json::nlohmann_json
  absl::strings)
add_executable(console_service main.cc)
target_link_libraries(console_service PRIVATE ct_console absl::flags absl::flags_parse)
