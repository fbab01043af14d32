"""The C and C++ package of one derived robot: headers, a CMake package config and a pkg-config
file beside the static libraries :func:`~phforce.codegen.build.compile_shared` archives.

A derive folder ``DIR`` holds, besides ``lib<robot>.so`` and ``generated/<robot>/``:

* ``lib<robot>.a``: the robot's generated code (its laws and ``<robot>_model()``);
* ``libphforce_runtime.a``: the runtime (``runtime/src``), the same for every robot;
* ``include/``: ``phforce.h`` (and the runtime's other public headers) and ``<robot>_model.h``;
* ``cmake/phforce_<robot>Config.cmake``: imported targets ``phforce::<robot>`` (linking
  ``phforce::runtime``) and ``phforce::runtime``;
* ``pkgconfig/phforce_<robot>.pc``.

Every robot's package defines the one shared ``phforce::runtime`` target (the first package
found defines it; a later one checks that its runtime is the same, by hash), so that several
robots link into one program with one copy of the runtime.
"""

from __future__ import annotations

import shutil
from pathlib import Path

from phforce.core.paths import runtime_dir

#: The runtime's static library in a derive folder.
RUNTIME_ARCHIVE = "libphforce_runtime.a"


def package_files(robot: str) -> tuple[str, ...]:
    """The package's files and folders in a derive folder, relative to it."""
    return (
        f"lib{robot}.a",
        RUNTIME_ARCHIVE,
        "include",
        f"cmake/phforce_{robot}Config.cmake",
        f"pkgconfig/phforce_{robot}.pc",
    )


def cmake_config(robot: str, runtime_sha256: str, version: str) -> str:
    """``phforce_<robot>Config.cmake``: the imported targets, relative to the file's folder."""
    return f"""# phforce {version}: CMake package of robot '{robot}', written by `phforce derive`.
# find_package(phforce_{robot}) gives the imported targets phforce::{robot} (the robot's
# generated code, linking phforce::runtime) and phforce::runtime (the C runtime, shared by
# every robot's package in one build).
get_filename_component(_phforce_{robot}_prefix "${{CMAKE_CURRENT_LIST_DIR}}/.." ABSOLUTE)
set(_phforce_{robot}_runtime_sha256 "{runtime_sha256}")

if(NOT TARGET phforce::runtime)
  add_library(phforce::runtime STATIC IMPORTED)
  set_target_properties(phforce::runtime PROPERTIES
    IMPORTED_LOCATION "${{_phforce_{robot}_prefix}}/{RUNTIME_ARCHIVE}"
    INTERFACE_INCLUDE_DIRECTORIES "${{_phforce_{robot}_prefix}}/include"
    PHFORCE_RUNTIME_SHA256 "${{_phforce_{robot}_runtime_sha256}}")
  if(UNIX)
    set_property(TARGET phforce::runtime APPEND PROPERTY INTERFACE_LINK_LIBRARIES m)
  endif()
else()
  get_target_property(_phforce_{robot}_have phforce::runtime PHFORCE_RUNTIME_SHA256)
  if(NOT _phforce_{robot}_have STREQUAL _phforce_{robot}_runtime_sha256)
    message(FATAL_ERROR
      "phforce_{robot}: its runtime (sha256 ${{_phforce_{robot}_runtime_sha256}}) differs from "
      "the phforce::runtime already defined (sha256 ${{_phforce_{robot}_have}}): derive every "
      "robot of one program with the same phforce")
  endif()
endif()

if(NOT TARGET phforce::{robot})
  add_library(phforce::{robot} STATIC IMPORTED)
  set_target_properties(phforce::{robot} PROPERTIES
    IMPORTED_LOCATION "${{_phforce_{robot}_prefix}}/lib{robot}.a"
    INTERFACE_INCLUDE_DIRECTORIES "${{_phforce_{robot}_prefix}}/include"
    INTERFACE_LINK_LIBRARIES phforce::runtime)
endif()

set(phforce_{robot}_VERSION "{version}")
set(phforce_{robot}_FOUND TRUE)
"""


def pkgconfig_file(robot: str, version: str) -> str:
    """``phforce_<robot>.pc``: paths relative to the file (``${pcfiledir}``), static libraries."""
    return f"""prefix=${{pcfiledir}}/..
includedir=${{prefix}}/include
libdir=${{prefix}}

Name: phforce_{robot}
Description: phforce force controller of robot '{robot}' (generated code and C runtime)
Version: {version}
Cflags: -I${{includedir}}
Libs: ${{libdir}}/lib{robot}.a ${{libdir}}/{RUNTIME_ARCHIVE} -lm
"""


def write_package(robot: str, gen_dir: Path, dest: Path, runtime_sha256: str, version: str) -> None:
    """Write ``include/``, the CMake config and the pkg-config file of ``robot`` into ``dest``
    (the static libraries are written by the compile)."""
    inc = dest / "include"
    inc.mkdir(parents=True)
    for header in sorted((runtime_dir() / "include").glob("*.h")):
        shutil.copyfile(header, inc / header.name)
    shutil.copyfile(gen_dir / f"{robot}_model.h", inc / f"{robot}_model.h")
    (dest / "cmake").mkdir()
    (dest / "cmake" / f"phforce_{robot}Config.cmake").write_text(
        cmake_config(robot, runtime_sha256, version)
    )
    (dest / "pkgconfig").mkdir()
    (dest / "pkgconfig" / f"phforce_{robot}.pc").write_text(pkgconfig_file(robot, version))
