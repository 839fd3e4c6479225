#!/usr/bin/env bash
# Installs the Debian packages hexpipe needs, only where missing (idempotent, quick when done):
#   libosmesa6 + libegl1  headless MuJoCo rendering (MUJOCO_GL=egl / osmesa)
#   openssh-server rsync  the deploy stage and its tests against a real sshd on 127.0.0.1
#   liburdfdom-tools      check_urdf: the test of the generated URDF
#   nodejs npm            Foxglove's TypeScript MCAP reader (@mcap/core) in the recording test
set -euo pipefail
need=()
for pkg in libosmesa6 libegl1 openssh-server openssh-client rsync liburdfdom-tools; do
  dpkg-query -W -f='${Status}' "$pkg" 2>/dev/null | grep -q "install ok installed" || need+=("$pkg")
done
# node may come from elsewhere (nodesource, nvm): only its absence asks for the Debian one
{ command -v node && command -v npm; } >/dev/null 2>&1 || need+=(nodejs npm)
[ ${#need[@]} -eq 0 ] && exit 0
SUDO=""; [ "$(id -u)" -ne 0 ] && SUDO="sudo"
echo "installing system packages: ${need[*]}"
$SUDO apt-get update -qq
DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends "${need[@]}" >/dev/null
