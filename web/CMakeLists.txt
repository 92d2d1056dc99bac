# The web viewer's files (`sculptor view`): the page sources (web/viewer/) and three.js from
# web/node_modules (`cd web && npm ci`), copied on every build into <build>/share/sculptor/web/,
# where the `sculptor` binary finds them (bin/../share/sculptor/web, also when installed).
# Copied at build time, not configure time, so that an `npm ci` after configuring is picked up;
# without node_modules only the page sources are copied and `sculptor view` says what to run.
set(SCULPTOR_WEB_BUILD_DIR ${PROJECT_BINARY_DIR}/share/sculptor/web)
add_custom_target(sculptor_web_assets
  COMMAND ${CMAKE_COMMAND} -DSOURCE_DIR=${CMAKE_CURRENT_SOURCE_DIR} -DDEST_DIR=${SCULPTOR_WEB_BUILD_DIR}
          -P ${CMAKE_CURRENT_SOURCE_DIR}/copy_assets.cmake
  COMMENT "Copying the web viewer's page and three.js into share/sculptor/web"
  VERBATIM)
install(DIRECTORY ${SCULPTOR_WEB_BUILD_DIR}/ DESTINATION ${CMAKE_INSTALL_DATADIR}/sculptor/web)
