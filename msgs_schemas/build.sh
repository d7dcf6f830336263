#!/usr/bin/env bash
# Build the difftransfer_interfaces ROS 2 interface package with plain cmake + make and
# install it into a venv prefix (no ROS system install, no colcon), as measured in
# shared/notes/ros2-from-pypi.md.
#
#   bash msgs_schemas/build.sh VENV_DIR
#
# VENV_DIR must hold ros-jazzy-rclpy and the rosidl / ament_cmake build dependencies
# (`make venv`). Build tree: build/difftransfer_interfaces (gitignored). Re-running after a
# success only re-runs make, which finds everything up to date.
set -euo pipefail

step="start"
log=""
first_error() {
  local pat
  for pat in '^[[:space:]]*([A-Za-z_][A-Za-z0-9_]*\.)*[A-Za-z_][A-Za-z0-9_]*(Error|Exception|Name|Type|Value|Invalid[A-Za-z]*): ' \
             '(^|[[:space:]])(fatal )?error: ' 'CMake Error' '\*\*\*'; do
    if grep -qE "${pat}" "$1"; then
      awk -v pat="${pat}" 'found && (!NF || ++n > 3) { exit } found { print; next } $0 ~ pat { print; found = 1; while ((getline l) > 0 && l !~ /[^[:space:]]/) {} if (l ~ /[^[:space:]]/) { print l; n = 1 } }' "$1"
      return 0
    fi
  done
  tail -n 1 "$1"
}
on_error() {
  local rc=$? first=""
  if [[ -n "${log}" && -s "${log}" ]]; then
    # The most telling error of the log (with its next few lines), so that the one line printed
    # says what went wrong: a Python exception, else a compiler error, else a CMake error.
    first="$(first_error "${log}" | tr -s '[:space:]' ' ' | sed 's/^ //; s/ $//' | cut -c1-400 || true)"
  fi
  echo "msgs_schemas/build.sh: FAILED (exit ${rc}) during '${step}'${first:+: ${first}}${log:+ (full output: ${log})}" >&2
  exit "${rc}"
}
trap on_error ERR

if [[ $# -ne 1 ]]; then
  echo "usage: bash msgs_schemas/build.sh VENV_DIR" >&2
  exit 2
fi

step="checking the venv"
repo_root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
if [[ ! -d "$1" ]]; then
  echo "msgs_schemas/build.sh: FAILED: venv directory '$1' not found (run 'make venv' first)" >&2
  exit 1
fi
venv="$(cd "$1" && pwd)"
py="${venv}/bin/python"
src="${repo_root}/msgs_schemas/difftransfer_interfaces"
build="${repo_root}/build/difftransfer_interfaces"
log="${repo_root}/build/difftransfer_interfaces.log"

if [[ ! -x "${py}" ]]; then
  echo "msgs_schemas/build.sh: FAILED: ${py} not found (run 'make venv' first)" >&2
  exit 1
fi
if [[ ! -f "${venv}/share/rosidl_default_generators/cmake/rosidl_default_generatorsConfig.cmake" ]]; then
  echo "msgs_schemas/build.sh: FAILED: rosidl_default_generators is not installed in ${venv} (run 'make venv' first)" >&2
  exit 1
fi
for tool in cmake make; do
  if ! command -v "${tool}" >/dev/null; then
    echo "msgs_schemas/build.sh: FAILED: '${tool}' not on PATH" >&2
    exit 1
  fi
done

# The generators (rosidl, ament) resolve packages through the ament index of the venv.
export AMENT_PREFIX_PATH="${venv}"
export CMAKE_PREFIX_PATH="${venv}"
export PATH="${venv}/bin:${PATH}"
# The venv's startup hook re-execs Python with LD_LIBRARY_PATH=sys.prefix/lib; set it here
# too so that the generator scripts started by make find the wheels' libraries at once.
export LD_LIBRARY_PATH="${venv}/lib${LD_LIBRARY_PATH:+:${LD_LIBRARY_PATH}}"

mkdir -p "${build}"
: >"${log}"
start=$(date +%s)

# Configure only when there is no cache, or the cache was made for another venv or source
# tree; otherwise make re-runs cmake by itself when CMakeLists.txt or package.xml change.
cache="${build}/CMakeCache.txt"
need_configure=1
if [[ -f "${cache}" ]] \
   && grep -qxF "CMAKE_INSTALL_PREFIX:PATH=${venv}" "${cache}" \
   && grep -qxF "Python3_EXECUTABLE:FILEPATH=${py}" "${cache}" \
   && grep -qxF "CMAKE_HOME_DIRECTORY:INTERNAL=${src}" "${cache}"; then
  need_configure=0
fi

if [[ ${need_configure} -eq 1 ]]; then
  step="cmake configure"
  rm -f "${cache}"
  cmake -S "${src}" -B "${build}" \
    -DCMAKE_PREFIX_PATH="${venv}" \
    -DCMAKE_INSTALL_PREFIX="${venv}" \
    -DPython3_EXECUTABLE="${py}" \
    -DBUILD_TESTING=OFF \
    >>"${log}" 2>&1
fi

step="make install"
make -C "${build}" -j"$(nproc)" install >>"${log}" 2>&1

step="import check"
# A fresh interpreter of the venv (its startup hook sets LD_LIBRARY_PATH) must import the
# generated modules, C extensions included.
"${py}" -c "from difftransfer_interfaces.msg import ActionSequence; \
from difftransfer_interfaces.srv import TransferToDelta; \
from difftransfer_interfaces.action import Transfer; \
ActionSequence(); TransferToDelta.Request(); Transfer.Goal()" >>"${log}" 2>&1

echo "difftransfer_interfaces installed into ${venv} in $(( $(date +%s) - start )) s (log: ${log})"
