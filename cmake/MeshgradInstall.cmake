include(GNUInstallDirs)
include(CMakePackageConfigHelpers)

get_property(layers GLOBAL PROPERTY MESHGRAD_LAYERS)
install(TARGETS ${layers} meshgrad EXPORT meshgradTargets
        ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
        LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR})
if(TARGET meshgrad_cli)
  install(TARGETS meshgrad_cli RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
endif()
foreach(dir autograd layers mesh models)
  install(DIRECTORY ${dir}/ DESTINATION include/meshgrad/${dir}
          FILES_MATCHING PATTERN "*.hpp" PATTERN "cli" EXCLUDE)
endforeach()
install(EXPORT meshgradTargets NAMESPACE meshgrad:: DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/meshgrad)
configure_package_config_file(cmake/meshgradConfig.cmake.in
  ${CMAKE_CURRENT_BINARY_DIR}/meshgradConfig.cmake
  INSTALL_DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/meshgrad)
write_basic_package_version_file(${CMAKE_CURRENT_BINARY_DIR}/meshgradConfigVersion.cmake
  COMPATIBILITY SameMinorVersion)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/meshgradConfig.cmake
              ${CMAKE_CURRENT_BINARY_DIR}/meshgradConfigVersion.cmake
        DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/meshgrad)
