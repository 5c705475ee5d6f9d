#!/usr/bin/env bash
# Runs one of the README's two quick-start commands as a newcomer would: on a minimal Debian 12
# made by debootstrap (no compiler, no CMake, no git), in a clean clone of this repository's
# committed HEAD, under chroot. For developers (root and network needed); not run by CI.
#
#   bash scripts/newcomer_check.sh test|demo [DIR]
#
# DIR (default /tmp/hemo-newcomer) must not exist or be empty: nothing there is overwritten.
# The command's output goes to DIR/newcomer.log as well as to the terminal.
set -euo pipefail

usage() { echo "usage: bash scripts/newcomer_check.sh test|demo [DIR]" >&2; exit 2; }
[ $# -ge 1 ] && [ $# -le 2 ] || usage
case "$1" in
  test) cmd="bash scripts/test.sh" ;;
  demo) cmd="bash scripts/demo.sh" ;;
  *) echo "newcomer_check: unknown command '$1' (test or demo)" >&2; usage ;;
esac
dir="${2:-/tmp/hemo-newcomer}"
repo="$(cd "$(dirname "$0")/.." && pwd)"

if [ "$(id -u)" -ne 0 ]; then
  echo "newcomer_check: debootstrap and chroot need root" >&2
  exit 1
fi
if [ -e "$dir" ] && [ -n "$(ls -A "$dir" 2>/dev/null)" ]; then
  echo "newcomer_check: $dir exists and is not empty; remove it or name another folder" >&2
  exit 1
fi
if ! command -v debootstrap >/dev/null 2>&1; then
  echo "newcomer_check: installing debootstrap"
  apt-get install -y -q debootstrap >/dev/null
fi
if [ -n "$(git -C "$repo" status --porcelain --untracked-files=no)" ]; then
  echo "newcomer_check: note: uncommitted changes are not part of the check (it clones HEAD)" >&2
fi

mkdir -p "$dir"
echo "newcomer_check: debootstrap --variant=minbase bookworm $dir"
log="$(mktemp)"
debootstrap --variant=minbase bookworm "$dir" http://deb.debian.org/debian >"$log" 2>&1 ||
  { echo "newcomer_check: debootstrap failed, see $log" >&2; exit 1; }
mv "$log" "$dir/debootstrap.log"
git clone -q "$repo" "$dir/root/hemo"
cp /etc/resolv.conf "$dir/etc/resolv.conf"
mount -t proc proc "$dir/proc"
trap 'umount "$dir/proc" 2>/dev/null || true' EXIT

echo "newcomer_check: chroot $dir: cd /root/hemo && $cmd"
start=$(date +%s)
set +e
chroot "$dir" /bin/bash -c "cd /root/hemo && $cmd" 2>&1 | tee "$dir/newcomer.log"
rc=${PIPESTATUS[0]}
set -e
echo "newcomer_check: '$cmd' exited $rc after $(( $(date +%s) - start )) s (log: $dir/newcomer.log)"
exit "$rc"
