# The Python package meshgrad (docs/python.md): the extension module meshgrad._meshgrad plus the
# pure-Python package files and type stubs, laid out in build/python/meshgrad/ so that
# PYTHONPATH=build/python imports it from the build tree; `cmake --install` copies the same
# folder to MESHGRAD_PYTHON_INSTALL_DIR (lib/pythonX.Y/site-packages under the prefix).
file(GLOB py_srcs CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
pybind11_add_module(meshgrad_python MODULE NO_EXTRAS ${py_srcs})
target_link_libraries(meshgrad_python PRIVATE meshgrad_models)
# Our static libraries (and the Eigen/OpenMesh code inlined into them) stay private to the module,
# so it cannot clash with another extension that bundles the same libraries.
target_link_options(meshgrad_python PRIVATE -Wl,--exclude-libs,ALL)
set(pkg_dir ${PROJECT_BINARY_DIR}/python/meshgrad)
set_target_properties(meshgrad_python PROPERTIES OUTPUT_NAME _meshgrad LIBRARY_OUTPUT_DIRECTORY ${pkg_dir})
target_compile_definitions(meshgrad_python PRIVATE MESHGRAD_VERSION="${PROJECT_VERSION}")

set(pkg_files __init__.py __init__.pyi metrics.py metrics.pyi py.typed)
foreach(f ${pkg_files})
  configure_file(meshgrad/${f} ${pkg_dir}/${f} COPYONLY)
endforeach()

set(MESHGRAD_PYTHON_INSTALL_DIR "lib/python${Python3_VERSION_MAJOR}.${Python3_VERSION_MINOR}/site-packages"
    CACHE STRING "Where `cmake --install` puts the Python package meshgrad (relative to the prefix)")
install(TARGETS meshgrad_python LIBRARY DESTINATION ${MESHGRAD_PYTHON_INSTALL_DIR}/meshgrad)
list(TRANSFORM pkg_files PREPEND ${pkg_dir}/)
install(FILES ${pkg_files} DESTINATION ${MESHGRAD_PYTHON_INSTALL_DIR}/meshgrad)
