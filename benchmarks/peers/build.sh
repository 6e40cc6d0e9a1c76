#!/bin/sh
# Builds benchmarks/peers/cgal_segment, cgal_vsa_mesh and cgal_shapes from their .cpp files.
# Needs Debian's libcgal-dev (CGAL 5.5, header-only) and libeigen3-dev:
#   apt-get install -y libcgal-dev libeigen3-dev
# CXX and CXXFLAGS may be overridden from the environment.
set -eu
here=$(cd "$(dirname "$0")" && pwd)
CXX=${CXX:-g++}
CXXFLAGS=${CXXFLAGS:--O2 -DNDEBUG}
EIGEN=${EIGEN_INCLUDE:-/usr/include/eigen3}

check_header() {
    if ! printf '#include <%s>\nint main() { return 0; }\n' "$1" |
        "$CXX" -std=c++17 -I"$EIGEN" -x c++ -fsyntax-only - 2>/dev/null; then
        echo "build.sh: <$1> not found: $2" >&2
        exit 1
    fi
}
check_header CGAL/version.h "install CGAL headers (apt-get install -y libcgal-dev)"
check_header Eigen/Dense "install Eigen (apt-get install -y libeigen3-dev) or set EIGEN_INCLUDE"

# shellcheck disable=SC2086
"$CXX" -std=c++17 $CXXFLAGS -DCGAL_EIGEN3_ENABLED -I"$EIGEN" \
    -o "$here/cgal_segment" "$here/cgal_segment.cpp" -lgmp -lmpfr
echo "built $here/cgal_segment"
# shellcheck disable=SC2086
"$CXX" -std=c++17 $CXXFLAGS -DCGAL_EIGEN3_ENABLED -I"$EIGEN" \
    -o "$here/cgal_vsa_mesh" "$here/cgal_vsa_mesh.cpp" -lgmp -lmpfr
echo "built $here/cgal_vsa_mesh"
# shellcheck disable=SC2086
"$CXX" -std=c++17 $CXXFLAGS -DCGAL_EIGEN3_ENABLED -I"$EIGEN" \
    -o "$here/cgal_shapes" "$here/cgal_shapes.cpp" -lgmp -lmpfr
echo "built $here/cgal_shapes"
