# The browser viewer (viewer/): bundled with esbuild into ${CMAKE_BINARY_DIR}/share/ego3dpose/viewer,
# where ego3dposed finds it relative to its executable (<exe dir>/../share/ego3dpose/viewer) and
# serves it on its WebSocket port. Included from the root CMakeLists.txt.
#
# npm ci runs in viewer/ (node_modules/ lives in the source tree, git-ignored) and only when
# package.json or package-lock.json changed, or node_modules/ is gone; it needs the npm registry
# the first time and then works from npm's cache (--prefer-offline). The bundler reruns when a
# viewer source changes.
option(EGO3DPOSE_BUILD_VIEWER "Bundle the browser viewer (npm)" ON)

if(EGO3DPOSE_BUILD_VIEWER)
  # esbuild and playwright-core need Node 18 or newer (Debian 12's nodejs is 18.19).
  set(EGO3DPOSE_NODE_MIN_VERSION 18)

  find_program(EGO3DPOSE_NODE_EXECUTABLE NAMES node nodejs DOC "Node.js, for the viewer's bundler and test")
  find_program(EGO3DPOSE_NPM_EXECUTABLE NAMES npm DOC "npm, for the viewer's packages")
  foreach(tool NODE NPM)
    if(NOT EGO3DPOSE_${tool}_EXECUTABLE)
      string(TOLOWER ${tool} name)
      message(FATAL_ERROR "EGO3DPOSE_BUILD_VIEWER is ON but '${name}' was not found: run "
        "scripts/setup.sh (it installs nodejs and npm), or configure with "
        "-DEGO3DPOSE_BUILD_VIEWER=OFF to build without the browser viewer.")
    endif()
  endforeach()
  execute_process(COMMAND ${EGO3DPOSE_NODE_EXECUTABLE} --version
    OUTPUT_VARIABLE node_version OUTPUT_STRIP_TRAILING_WHITESPACE RESULT_VARIABLE node_result)
  string(REGEX MATCH "^v([0-9]+)" node_major "${node_version}")
  if(NOT node_result EQUAL 0 OR NOT node_major OR CMAKE_MATCH_1 LESS EGO3DPOSE_NODE_MIN_VERSION)
    message(FATAL_ERROR "the viewer needs Node.js ${EGO3DPOSE_NODE_MIN_VERSION} or newer; "
      "${EGO3DPOSE_NODE_EXECUTABLE} is '${node_version}'. Run scripts/setup.sh, or configure with "
      "-DEGO3DPOSE_BUILD_VIEWER=OFF.")
  endif()

  get_filename_component(EGO3DPOSE_VIEWER_SOURCE_DIR "${CMAKE_CURRENT_LIST_DIR}/../viewer" ABSOLUTE)
  set(EGO3DPOSE_VIEWER_DIR "${CMAKE_BINARY_DIR}/share/ego3dpose/viewer")
  set(viewer_src "${EGO3DPOSE_VIEWER_SOURCE_DIR}")

  # npm writes node_modules/.package-lock.json on every install; listing it as an output makes a
  # deleted node_modules/ reinstall too, while the stamp is this build tree's own record.
  set(viewer_npm_stamp "${CMAKE_BINARY_DIR}/viewer/npm-ci.stamp")
  add_custom_command(
    OUTPUT ${viewer_npm_stamp} ${viewer_src}/node_modules/.package-lock.json
    COMMAND ${EGO3DPOSE_NPM_EXECUTABLE} ci --no-audit --no-fund --prefer-offline
    COMMAND ${CMAKE_COMMAND} -E touch ${viewer_npm_stamp}
    DEPENDS ${viewer_src}/package.json ${viewer_src}/package-lock.json
    WORKING_DIRECTORY ${viewer_src}
    COMMENT "viewer: npm ci"
    VERBATIM)

  file(GLOB viewer_modules CONFIGURE_DEPENDS ${viewer_src}/src/*.js)
  set(viewer_outputs
    ${EGO3DPOSE_VIEWER_DIR}/index.html ${EGO3DPOSE_VIEWER_DIR}/style.css ${EGO3DPOSE_VIEWER_DIR}/viewer.js)
  add_custom_command(
    OUTPUT ${viewer_outputs}
    COMMAND ${EGO3DPOSE_NODE_EXECUTABLE} ${viewer_src}/build.mjs ${EGO3DPOSE_VIEWER_DIR}
    # Newer than every input even if a tool left an unchanged file alone.
    COMMAND ${CMAKE_COMMAND} -E touch ${viewer_outputs}
    DEPENDS ${viewer_npm_stamp} ${viewer_src}/build.mjs ${viewer_src}/index.html
            ${viewer_src}/style.css ${viewer_modules}
    WORKING_DIRECTORY ${viewer_src}
    COMMENT "viewer: bundling into share/ego3dpose/viewer"
    VERBATIM)
  add_custom_target(viewer ALL DEPENDS ${viewer_outputs})

  # share/ego3dpose/viewer beside bin/, as the daemon looks for it relative to its executable.
  install(DIRECTORY ${EGO3DPOSE_VIEWER_DIR} DESTINATION share/ego3dpose)
endif()
