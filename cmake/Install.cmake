# `cmake --install build [--prefix /usr]`: binaries, the systemd unit, the config and rig files,
# the shipped model. The installed config serves from cameras (capture.source v4l2_sbs) and names
# installed paths; it is derived from config/ego3dpose.yaml here so the two never drift apart.
include(GNUInstallDirs)

set(EGO3DPOSE_CONFIG_DIR "${CMAKE_INSTALL_FULL_SYSCONFDIR}/ego3dpose")
set(EGO3DPOSE_MODEL_DIR "${CMAKE_INSTALL_FULL_DATADIR}/ego3dpose/models")

file(READ ${PROJECT_SOURCE_DIR}/config/ego3dpose.yaml config_text)
string(REPLACE "rig: config/rigs/" "rig: rigs/" config_text "${config_text}")
string(REPLACE "checkpoint: models/" "checkpoint: ${EGO3DPOSE_MODEL_DIR}/" config_text "${config_text}")
string(REPLACE "  source: replay_euroc" "  source: v4l2_sbs" config_text "${config_text}")
# The installed rig's cameras are 1024x1024, so the side-by-side frame is 2048x1024: a camera
# mode the rig does not describe is refused at start-up (check_source_matches_rig), and
# ctest installed_config checks that this file passes `ego3dpose config check`.
string(REGEX REPLACE "\n  width: [0-9]+" "\n  width: 2048" config_text "${config_text}")
string(REGEX REPLACE "\n  height: [0-9]+" "\n  height: 1024" config_text "${config_text}")
string(REPLACE "This bundled config replays the held-out demo sequence instead."
               "(The repository's config replays a demo sequence instead.)" config_text "${config_text}")
file(WRITE ${CMAKE_BINARY_DIR}/installed/ego3dpose.yaml "${config_text}")

file(READ ${PROJECT_SOURCE_DIR}/systemd/ego3dpose.service unit_text)
string(REPLACE "/usr/bin/ego3dposed" "${CMAKE_INSTALL_FULL_BINDIR}/ego3dposed" unit_text "${unit_text}")
string(REPLACE "/etc/ego3dpose/" "${EGO3DPOSE_CONFIG_DIR}/" unit_text "${unit_text}")
file(WRITE ${CMAKE_BINARY_DIR}/installed/ego3dpose.service "${unit_text}")

install(FILES ${CMAKE_BINARY_DIR}/installed/ego3dpose.yaml DESTINATION ${EGO3DPOSE_CONFIG_DIR})
install(DIRECTORY ${PROJECT_SOURCE_DIR}/config/rigs DESTINATION ${EGO3DPOSE_CONFIG_DIR})
install(DIRECTORY ${PROJECT_SOURCE_DIR}/config/synth DESTINATION ${EGO3DPOSE_CONFIG_DIR})
install(FILES ${CMAKE_BINARY_DIR}/installed/ego3dpose.service
        DESTINATION ${CMAKE_INSTALL_PREFIX}/lib/systemd/system)
install(FILES ${PROJECT_SOURCE_DIR}/systemd/60-ego3dpose-iio.rules
        DESTINATION ${CMAKE_INSTALL_PREFIX}/lib/udev/rules.d)
install(DIRECTORY ${PROJECT_SOURCE_DIR}/models/ DESTINATION ${EGO3DPOSE_MODEL_DIR} OPTIONAL
        FILES_MATCHING PATTERN "*.ckpt")
install(FILES ${PROJECT_SOURCE_DIR}/README.md DESTINATION ${CMAKE_INSTALL_DOCDIR})
install(DIRECTORY ${PROJECT_SOURCE_DIR}/docs/ DESTINATION ${CMAKE_INSTALL_DOCDIR})
