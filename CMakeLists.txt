cmake_minimum_required(VERSION 3.18)
project(${SKBUILD_PROJECT_NAME} VERSION ${SKBUILD_PROJECT_VERSION} LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()

find_package(Eigen3 3.3 NO_MODULE QUIET)
if(NOT Eigen3_FOUND)
  message(FATAL_ERROR "Eigen 3 not found: install it with `apt-get install libeigen3-dev`.")
endif()
find_package(Ceres QUIET)
if(NOT Ceres_FOUND)
  message(FATAL_ERROR "Ceres Solver not found: install it with `apt-get install libceres-dev`.")
endif()

set(PYBIND11_FINDPYTHON ON)
find_package(pybind11 CONFIG REQUIRED)

add_library(clasp_core STATIC
  cpp/src/chain.cpp
  cpp/src/kinematics.cpp
  cpp/src/shoulder.cpp
  cpp/src/so3.cpp
  cpp/src/ik.cpp
  cpp/src/dexterity.cpp
  cpp/src/profile.cpp)
target_include_directories(clasp_core PUBLIC cpp/include)
# TinySolver is header-only; only its headers (and Eigen) are needed, not libceres itself.
target_include_directories(clasp_core SYSTEM PUBLIC $<TARGET_PROPERTY:Ceres::ceres,INTERFACE_INCLUDE_DIRECTORIES>)
target_link_libraries(clasp_core PUBLIC Eigen3::Eigen)
set_target_properties(clasp_core PROPERTIES POSITION_INDEPENDENT_CODE ON)
# Warnings are errors in our own code (Eigen and Ceres come in as system headers).
target_compile_options(clasp_core PRIVATE -Wall -Wextra -Werror)

find_package(Threads REQUIRED)
pybind11_add_module(_native cpp/python/bindings.cpp)
target_link_libraries(_native PRIVATE clasp_core Threads::Threads)
target_compile_options(_native PRIVATE -Wall -Wextra -Werror)
install(TARGETS _native DESTINATION clasp_cli)

# The gripper bench's band physics calls MuJoCo's C API on the bench model Python builds, so it
# links the library of the mujoco package installed beside this one (its headers ship with it;
# pyproject.toml pins the version the module is built and run against).
execute_process(
  COMMAND "${Python_EXECUTABLE}" -c "import mujoco, os; print(os.path.dirname(mujoco.__file__))"
  OUTPUT_VARIABLE MUJOCO_PACKAGE_DIR OUTPUT_STRIP_TRAILING_WHITESPACE RESULT_VARIABLE MUJOCO_FOUND)
if(NOT MUJOCO_FOUND EQUAL 0)
  message(FATAL_ERROR "the mujoco Python package is needed to build clasp_cli._bands: pip install the version pyproject.toml pins")
endif()
file(GLOB MUJOCO_LIBRARY "${MUJOCO_PACKAGE_DIR}/libmujoco.so.*")
pybind11_add_module(_bands cpp/mujoco/bands_module.cpp cpp/mujoco/band_traction.cpp)
target_include_directories(_bands SYSTEM PRIVATE "${MUJOCO_PACKAGE_DIR}/include")
target_link_libraries(_bands PRIVATE "${MUJOCO_LIBRARY}")
target_compile_options(_bands PRIVATE -Wall -Wextra -Werror)
# Installed, the library lies in site-packages/mujoco beside site-packages/clasp_cli; imported
# after `import mujoco` (as the bench does), the loaded library is found by its name.
set_target_properties(_bands PROPERTIES INSTALL_RPATH "$ORIGIN/../mujoco" BUILD_WITH_INSTALL_RPATH ON)
install(TARGETS _bands DESTINATION clasp_cli)
