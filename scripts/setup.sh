#!/usr/bin/env bash
# Installs what the project needs, idempotently: Debian packages, the Python virtual
# environment in .venv (tests and Python tools), and the release build of every binary.
# Called by scripts/test.sh and scripts/demo.sh; safe to run again.
set -euo pipefail
cd "$(dirname "$0")/.."

# libosmesa6: MuJoCo renders the simulated camera on the CPU (MUJOCO_GL=osmesa).
# fonts-dejavu-core: the text of `feeding analyze --plot-dir` plots (DejaVu Sans, read at run time).
apt_packages=(iproute2 python3-venv libosmesa6 libopencv-dev clang libclang-dev fonts-dejavu-core libssl-dev pkg-config openssl chromium)
missing=()
for p in "${apt_packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
# python3-venv is only needed when this Python cannot make a venv by itself.
if python3 -c "import ensurepip, venv" 2>/dev/null; then
  missing=("${missing[@]/python3-venv}")
fi
missing=($(printf '%s\n' "${missing[@]}" | grep -v '^$' || true))
if ((${#missing[@]})); then
  echo "setup: installing Debian packages: ${missing[*]}"
  if [[ $(id -u) -ne 0 ]]; then SUDO=sudo; else SUDO=; fi
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq "${missing[@]}" >/dev/null
fi

if [[ ! -x .venv/bin/python ]]; then
  echo "setup: creating .venv"
  python3 -m venv .venv
fi
stamp=.venv/.requirements.sha256
want=$(sha256sum tests/requirements.txt | cut -d' ' -f1)
if [[ ! -f $stamp || $(cat "$stamp") != "$want" ]]; then
  echo "setup: installing Python packages"
  .venv/bin/pip install -q --disable-pip-version-check -r tests/requirements.txt
  echo "$want" > "$stamp"
fi

echo "setup: building (release)"
cargo build --release --workspace --bins --quiet
