# parts: parts.json (geodesic balls on the canonical mesh), `canomap parts serve` (cpp-httplib +
# the three.js page from web/, embedded at build time) and `canomap parts render`.
enable_language(ASM)

# The page: web/src bundled by esbuild (npm, web/package-lock.json; scripts/install-deps.sh runs
# `npm ci`). The bundle loads nothing from the internet.
set(WEB_DIR ${PROJECT_SOURCE_DIR}/web)
set(ESBUILD ${WEB_DIR}/node_modules/.bin/esbuild)
if(NOT EXISTS ${ESBUILD} OR NOT EXISTS ${WEB_DIR}/node_modules/three/package.json)
  message(FATAL_ERROR "web/node_modules is missing: run `make deps` (scripts/install-deps.sh runs `npm ci` in web/)")
endif()
file(GLOB WEB_SOURCES CONFIGURE_DEPENDS ${WEB_DIR}/src/*.js)
set(WEB_APP_JS ${CMAKE_CURRENT_BINARY_DIR}/web/app.js)
add_custom_command(
  OUTPUT ${WEB_APP_JS}
  COMMAND ${ESBUILD} ${WEB_DIR}/src/main.js --bundle --minify --format=iife --target=es2020 --log-level=warning --outfile=${WEB_APP_JS}
  DEPENDS ${WEB_SOURCES} ${WEB_DIR}/package-lock.json
  WORKING_DIRECTORY ${WEB_DIR}
  COMMENT "esbuild: bundling the parts page (web/src) with three.js")
add_custom_target(canomap_web DEPENDS ${WEB_APP_JS})

set(CANOMAP_WEB_INDEX ${WEB_DIR}/index.html)
set(CANOMAP_WEB_APP_JS ${WEB_APP_JS})
configure_file(src/web_assets.S.in ${CMAKE_CURRENT_BINARY_DIR}/web_assets.S @ONLY)
set_source_files_properties(${CMAKE_CURRENT_BINARY_DIR}/web_assets.S PROPERTIES OBJECT_DEPENDS "${WEB_APP_JS};${CANOMAP_WEB_INDEX}")

# libcpp-httplib-dev: Debian builds it as a shared library; its pkg-config file carries the
# feature defines that must match that build.
find_package(PkgConfig REQUIRED)
pkg_check_modules(HTTPLIB REQUIRED IMPORTED_TARGET cpp-httplib)

add_library(canomap_parts
  src/parts.cpp
  src/render.cpp
  src/server.cpp
  ${CMAKE_CURRENT_BINARY_DIR}/web_assets.S)
add_dependencies(canomap_parts canomap_web)
target_include_directories(canomap_parts PUBLIC include PRIVATE src)
target_include_directories(canomap_parts SYSTEM PRIVATE ${OpenCV_INCLUDE_DIRS})
target_link_libraries(canomap_parts
  PUBLIC canomap_core
  PRIVATE canomap_annotator PkgConfig::HTTPLIB ${OpenCV_LIBS} nlohmann_json::nlohmann_json Threads::Threads)
