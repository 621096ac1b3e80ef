#!/usr/bin/env bash
# All set-up on a fresh machine: the Debian libraries Open3D needs, a virtual environment in
# .venv, and voodoo with its test tools installed into it (editable). Safe to run again.
set -euo pipefail
cd "$(dirname "$0")/.."

missing=()
for pkg in libusb-1.0-0 libgl1 libgomp1; do
  dpkg -s "$pkg" >/dev/null 2>&1 || missing+=("$pkg")
done
if [ ${#missing[@]} -gt 0 ]; then
  echo "installing Debian packages: ${missing[*]}"
  sudo_cmd=""
  [ "$(id -u)" -ne 0 ] && sudo_cmd="sudo"
  $sudo_cmd apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $sudo_cmd apt-get install -y -qq "${missing[@]}" >/dev/null
fi

python=${PYTHON:-python3}
[ -x .venv/bin/python ] || "$python" -m venv .venv
.venv/bin/python -m pip install -q --upgrade pip
.venv/bin/python -m pip install -q -e ".[test]"
# numba compiles the tracker's kernels once and keeps them on disk: do it now, not in the first run
.venv/bin/python -c "from voodoo_cli.tracker import kernels; print(f'tracker kernels compiled in {kernels.warm_up():.0f} s')"
# the front-ends' kernels (ToF, stereo, skin, fusion) compile on the first frame that uses them:
# track the bundled demo once with every input, so that they too are on disk before a first run
demo_out=$(mktemp -d)
start=$SECONDS
.venv/bin/voodoo track recordings/demo.mcap --out "$demo_out" --inputs fused --no-progress >/dev/null
rm -rf "$demo_out"
echo "front-end kernels compiled (a demo track) in $((SECONDS - start)) s"
echo "voodoo is installed in .venv (run it as .venv/bin/voodoo)"
