# probe: what the robot runs, for `deploy --setup --robot-python auto`: each python3.N on PATH
# (N >= 8), the machine and the glibc version.
for n in 13 12 11 10 9 8; do
  if command -v "python3.$n" >/dev/null 2>&1; then emit python "3.$n"; fi
done
if command -v python3 >/dev/null 2>&1; then
  emit python3 "$(python3 -c 'import sys; print("%d.%d" % sys.version_info[:2])' 2>/dev/null || true)"
fi
emit machine "$(uname -m)"
emit glibc "$(getconf GNU_LIBC_VERSION 2>/dev/null | sed 's/^glibc //' || true)"
