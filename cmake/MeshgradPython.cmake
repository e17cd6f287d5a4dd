# The Python module (python/, docs/python.md): on when pybind11 and the Python headers are found.
# MESHGRAD_PYTHON=ON (the default) means "build it if possible"; without pybind11-dev or
# python3-dev it is skipped with a status message and the library and the CLI build as before.
# Sets MESHGRAD_PYTHON_BUILT (the module target exists) and MESHGRAD_PYTHON_TESTS (the
# interpreter also imports numpy and pytest, so tests/python/ can run).
set(MESHGRAD_PYTHON_BUILT OFF)
set(MESHGRAD_PYTHON_TESTS OFF)
if(MESHGRAD_PYTHON)
  # The first python3 on PATH may be a pyenv or venv interpreter without numpy; prefer one that
  # imports numpy (the module needs it at run time). -DPython3_EXECUTABLE=... overrides.
  if(NOT Python3_EXECUTABLE)
    find_program(_mg_path_python3 NAMES python3 NO_CACHE)
    foreach(candidate ${_mg_path_python3} /usr/bin/python3)
      execute_process(COMMAND ${candidate} -c "import numpy" RESULT_VARIABLE rc OUTPUT_QUIET ERROR_QUIET)
      if(rc EQUAL 0)
        set(Python3_EXECUTABLE ${candidate} CACHE FILEPATH "Python interpreter the meshgrad module is built for")
        break()
      endif()
    endforeach()
  endif()
  find_package(Python3 COMPONENTS Interpreter Development.Module QUIET)
  if(Python3_FOUND)
    find_package(pybind11 CONFIG QUIET)
  endif()
  if(Python3_FOUND AND pybind11_FOUND)
    set(MESHGRAD_PYTHON_BUILT ON)
    execute_process(COMMAND ${Python3_EXECUTABLE} -c "import numpy, pytest" RESULT_VARIABLE rc OUTPUT_QUIET ERROR_QUIET)
    if(rc EQUAL 0)
      set(MESHGRAD_PYTHON_TESTS ON)
    else()
      message(STATUS "meshgrad: ${Python3_EXECUTABLE} cannot import numpy and pytest; the python: tests are not registered (python3-numpy, python3-pytest)")
    endif()
    message(STATUS "meshgrad: Python module on (Python ${Python3_VERSION}, ${Python3_EXECUTABLE}; pybind11 ${pybind11_VERSION})")
    add_subdirectory(python)
  else()
    message(STATUS "meshgrad: Python module off (pybind11-dev and python3-dev not both found); the library and the CLI build without it")
  endif()
endif()
