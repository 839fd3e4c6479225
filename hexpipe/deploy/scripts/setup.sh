# setup DIR HASH PYTHON: make DIR/venv from release HASH's wheelhouse, offline (--no-index),
# and check `hexpipe run --help` in it. Each setup gets DIR/venvs/HASH (venvs are not
# relocatable) and DIR/venv is switched to it with one rename, so a failed setup changes nothing.
dir=$1 hash=$2 py=$3
cd "$dir"
rel="$(pwd -P)/releases/$hash"
[ -f "$rel/wheelhouse/wheelhouse.json" ] || die "release $hash has no wheelhouse; deploy with --setup"
command -v "$py" >/dev/null 2>&1 || die "$py is not installed on the robot (Ubuntu 18.04: sudo apt install python3.8 python3.8-venv)"
have=$("$py" -c 'import sys; print("%d.%d" % sys.version_info[:2])')
want=$(sed -n 's/.*"python": "\([0-9.]*\)".*/\1/p' "$rel/wheelhouse/wheelhouse.json" | head -1)
[ "$have" = "$want" ] || die "$py is Python $have but the wheelhouse is for $want; pass --robot-python $have"
venv="$(pwd -P)/venvs/$hash"
rm -rf "$venv"
mkdir -p venvs
"$py" -m venv --without-pip "$venv" >/dev/null 2>&1 || die "$py -m venv failed (Ubuntu: sudo apt install python$have-venv)"
pipwhl=$(ls "$rel"/wheelhouse/pip-*.whl 2>/dev/null | head -1)
[ -n "$pipwhl" ] || die "the wheelhouse has no pip wheel"
if ! out=$("$venv/bin/python" "$pipwhl/pip" install -q --disable-pip-version-check --no-index \
    --find-links "$rel/wheelhouse" --find-links "$rel/wheels" pip hexpipe 2>&1); then
  die "pip install --no-index failed: $(printf '%s' "$out" | tail -n 2 | tr '\n' ' ')"
fi
"$venv/bin/hexpipe" run --help >/dev/null 2>&1 || die "hexpipe run --help failed in $venv"
switch_link "venvs/$hash" venv
emit venv "$(pwd -P)/venv"
emit python "$have"
emit hexpipe "$("$venv/bin/python" -c 'import hexpipe; print(hexpipe.__version__)')"
emit check "hexpipe run --help ok"
