# Two robots' phforce controllers in one C++17 program. Derive each robot first, then point
# CMAKE_PREFIX_PATH at the derive folders:
#   phforce derive planar_elbow --out build/planar_elbow
#   phforce derive ur5 --out build/ur5
#   cmake -S . -B build/cmake -DCMAKE_PREFIX_PATH="$PWD/build/planar_elbow;$PWD/build/ur5"
#   cmake --build build/cmake && build/cmake/cpp_controller
cmake_minimum_required(VERSION 3.16)
project(phforce_cpp_controller LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)

# each package gives phforce::<robot>; both link the one phforce::runtime
find_package(phforce_planar_elbow REQUIRED)
find_package(phforce_ur5 REQUIRED)

add_executable(cpp_controller main.cpp)
target_include_directories(cpp_controller PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/include)
if(CMAKE_CXX_COMPILER_ID MATCHES "GNU|Clang")
  target_compile_options(cpp_controller PRIVATE -Wall -Wextra -Werror)
endif()
target_link_libraries(cpp_controller PRIVATE phforce::planar_elbow phforce::ur5)
